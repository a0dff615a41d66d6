//! The web console in a real browser: headless Chromium (Debian's package,
//! installed by `scripts/browser/setup.sh`) driven through chromedriver by a
//! WebDriver client. It starts the daemon on 127.0.0.1, opens the console,
//! submits a campaign on the emulated station with a person doing the
//! operator's part (`tests/console/`), sees progress and each trial's
//! figures appear, answers every operator prompt by clicking in the page,
//! and sees the report; the page reports no errors. Screenshots at a laptop
//! width (1366×768) and a phone width (390×844) are kept in
//! `target/console-screenshots/`. How long after its read-back each trial's
//! figures were on the page is logged, not asserted (a test is no timer).
//!
//! Skips, and says why, when chromedriver is not installed; fails then under
//! `RIG_REQUIRE_BROWSER=1`, which `.ci/run` sets after installing it.

mod common;
use common::daemon::*;
use common::{ROOT, skip_or_fail_unless};

use fantoccini::{Client, Locator};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long the whole campaign may take before the test gives up: it runs
/// in well under a minute; this only keeps a broken page from hanging CI.
const GIVE_UP: Duration = Duration::from_secs(240);

/// Chromedriver, killed when dropped.
struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The browser's console log, through chromedriver's log endpoint (not in
/// the W3C protocol, so issued as a raw command).
#[derive(Debug)]
struct BrowserLog;

impl fantoccini::wd::WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(
        &self,
        base: &url::Url,
        session: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or("")))
    }
    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (http::Method::POST, Some(r#"{"type":"browser"}"#.into()))
    }
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|f| f.is_file())
}

fn shots() -> PathBuf {
    let dir = Path::new(ROOT).join("target/console-screenshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

async fn shoot(client: &Client, name: &str) {
    let png = client.screenshot().await.unwrap();
    assert!(png.len() > 1000, "screenshot {name} is empty");
    let path = shots().join(format!("{name}.png"));
    std::fs::write(&path, png).unwrap();
    eprintln!("console: screenshot {}", path.display());
}

/// Click the element `locator` finds.
async fn click(client: &Client, locator: Locator<'_>) {
    client
        .find(locator)
        .await
        .unwrap_or_else(|e| panic!("{locator:?}: {e}"))
        .click()
        .await
        .unwrap();
}

/// Pick `campaign` in the submit form and submit it.
async fn submit(client: &Client, campaign: &str) {
    let option = format!("#campaign-file option[value='{campaign}']");
    click(client, Locator::Css(&option)).await;
    click(client, Locator::Id("submit")).await;
}

async fn js(client: &Client, script: &str) -> Value {
    client.execute(script, vec![]).await.unwrap()
}

/// Start chromedriver on a free port and open a headless Chromium session.
async fn browser(driver_path: &Path) -> (Driver, Client) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let driver = Driver(
        Command::new(driver_path)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let started = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "chromedriver did not listen on {port}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        // No calls home: on a machine with no network they only fail, many
        // at a time, and slow the browser down.
        serde_json::json!({"args": [
            "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1366,768",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-quic", "--no-first-run"
        ]}),
    );
    caps.insert(
        "goog:loggingPrefs".into(),
        serde_json::json!({"browser": "ALL"}),
    );
    let client =
        fantoccini::ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps)
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
            .unwrap_or_else(|e| panic!("chromedriver: {e}"));
    (driver, client)
}

/// What the page shows of an open prompt, if one is open.
async fn open_prompt(client: &Client) -> Option<(String, String, Vec<String>, String)> {
    let v = js(
        client,
        "const d = document.getElementById('prompt'); if (!d.open) return null;
         return [document.getElementById('prompt-text').textContent,
                 document.getElementById('prompt-hint').textContent,
                 [...document.querySelectorAll('#prompt-choices button')].filter(b => !b.disabled).map(b => b.dataset.choice),
                 document.getElementById('prompt-timeout').textContent];",
    )
    .await;
    let a = v.as_array()?;
    let text = |i: usize| a[i].as_str().unwrap_or("").to_string();
    let choices = a[2]
        .as_array()?
        .iter()
        .filter_map(|c| c.as_str().map(String::from))
        .collect();
    Some((text(0), text(1), choices, text(3)))
}

#[tokio::test]
async fn a_campaign_runs_from_the_console_with_its_prompts_answered_in_the_page() {
    let Some(driver_path) = which("chromedriver") else {
        skip_or_fail_unless(
            "RIG_REQUIRE_BROWSER",
            "console_browser",
            "chromedriver is not installed (scripts/browser/setup.sh installs it)",
        );
        return;
    };
    let _ = std::fs::remove_file(shots().join("console.log"));
    let runs = std::env::temp_dir().join(format!("rig-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&runs);
    let d = daemon(&runs, &[]);
    let (_driver, client) = browser(&driver_path).await;

    client.goto(&format!("{}/", d.url)).await.unwrap();
    client
        .wait()
        .at_most(Duration::from_secs(20))
        .for_element(Locator::Css(
            "#campaign-file option[value='tests/console/console.toml']",
        ))
        .await
        .expect("the console offers the test campaign among the allowed files");
    submit(&client, "tests/console/console.toml").await;

    let started = Instant::now();
    let mut answered: Vec<(String, String)> = Vec::new();
    let mut plots_seen = 0;
    let mut progress_seen = false;
    let mut laptop_prompt_shot = false;
    let mut phone = false;
    let mut phone_prompt_shot = false;
    let mut phone_figures_shot = false;
    let mut slope_answers = 0;
    loop {
        assert!(
            started.elapsed() < GIVE_UP,
            "the campaign did not finish in the page within {GIVE_UP:?}; answered {answered:?}"
        );
        let state = js(
            &client,
            "return [document.getElementById('job-state').textContent,
                     document.getElementById('step-what').textContent,
                     document.getElementById('progress').value,
                     document.getElementById('figures').dataset.count || '0',
                     document.getElementById('figures').dataset.readBackMs || '',
                     document.getElementById('figures').dataset.shownMs || '',
                     document.getElementById('figures').querySelectorAll('img').length,
                     document.getElementById('report-box').hidden,
                     document.getElementById('plot-title').textContent];",
        )
        .await;
        let s = state.as_array().unwrap();
        let job_state = s[0].as_str().unwrap_or("");
        if !s[1].as_str().unwrap_or("").is_empty() {
            progress_seen = true;
        }
        let count: usize = s[3].as_str().unwrap_or("0").parse().unwrap_or(0);
        if count > plots_seen {
            plots_seen = count;
            if plots_seen == 1 {
                shoot(&client, "laptop-figures").await;
            }
            if phone && !phone_figures_shot {
                shoot(&client, "phone-figures").await;
                phone_figures_shot = true;
            }
        }
        if job_state == "failed" || job_state == "cancelled" {
            let errors = js(&client, "return window.rigErrors;").await;
            panic!("the campaign {job_state} in the page: {state}; the page's errors: {errors}");
        }
        if !s[7].as_bool().unwrap_or(true) {
            break;
        }
        if let Some((text, hint, choices, timeout)) = open_prompt(&client)
            .await
            // No choice enabled: the answer just clicked is on its way, and
            // the dialog closes when the daemon has it.
            .filter(|(_, _, choices, _)| !choices.is_empty())
        {
            assert!(
                timeout.contains("no answer") && timeout.contains("robot is stopped"),
                "the dialog states the timeout and what happens then: {timeout:?}"
            );
            if !laptop_prompt_shot {
                shoot(&client, "laptop-prompt").await;
                laptop_prompt_shot = true;
            }
            if phone && !phone_prompt_shot {
                shoot(&client, "phone-prompt").await;
                phone_prompt_shot = true;
            }
            // An instruction takes "done"; a question is answered with what
            // the rehearsal's twin did, as a person watching it would.
            let choice = if choices == ["done"] {
                "done".to_string()
            } else {
                slope_answers += 1;
                choices
                    .iter()
                    .find(|c| hint.contains(&format!("it {c} ")))
                    .cloned()
                    .unwrap_or_else(|| panic!("no choice of {choices:?} in the hint {hint:?}"))
            };
            click(
                &client,
                Locator::Css(&format!("#prompt-choices button[data-choice='{choice}']")),
            )
            .await;
            answered.push((text, choice));
            // Half way through the prompts the window becomes a phone's.
            if answered.len() == 3 && !phone {
                client.set_window_size(390, 844).await.unwrap();
                phone = true;
            }
            continue;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    shoot(&client, "phone-report").await;
    client.set_window_size(1366, 768).await.unwrap();
    shoot(&client, "laptop-report").await;

    let results = js(
        &client,
        "return [...document.querySelectorAll('#results tbody tr')].map(r => r.textContent);",
    )
    .await;
    let report = js(&client, "return document.getElementById('report').srcdoc;").await;
    let errors = js(&client, "return window.rigErrors;").await;
    let plots = js(&client, "return window.rigPlots;").await;
    // Measured, not asserted: the done-when line asks for it in the log,
    // which .ci/run prints.
    let mut log_lines = Vec::new();
    for p in plots.as_array().unwrap() {
        log_lines.push(format!(
            "console: {} trial {}: {} figures decoded in the page {} ms after the daemon read its telemetry back",
            p["protocol"].as_str().unwrap_or(""),
            p["trial"].as_u64().unwrap_or(0) + 1,
            p["figures"],
            p["shownMs"].as_f64().unwrap_or(f64::NAN) - p["readBackMs"].as_f64().unwrap_or(f64::NAN)
        ));
    }

    // Cancelled from the page while a prompt waits: through the dialog's
    // own cancel button and the confirmation.
    submit(&client, "tests/console/console.toml").await;
    client
        .wait()
        .at_most(Duration::from_secs(60))
        .for_element(Locator::Css("#prompt[open][data-id]"))
        .await
        .expect("the second campaign's first prompt opens");
    click(&client, Locator::Id("prompt-cancel")).await;
    client
        .wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Css("#confirm[open]"))
        .await
        .expect("cancel asks to be confirmed");
    shoot(&client, "laptop-cancel").await;
    click(&client, Locator::Id("confirm-yes")).await;
    let cancelled_at = Instant::now();
    loop {
        let v = js(
            &client,
            "return [document.getElementById('job-id').textContent, document.getElementById('job-state').textContent, document.getElementById('prompt').open];",
        )
        .await;
        if v[0] == "c0002" && v[1] == "cancelled" && v[2] == false {
            break;
        }
        assert!(
            cancelled_at.elapsed() < Duration::from_secs(60),
            "the page did not show the campaign cancelled and its prompt gone: {v}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    // The paper's campaign end to end from the page, on the default
    // (emulated) station, where the twin plays the operator.
    submit(&client, "protocols/paper.toml").await;
    let paper_started = Instant::now();
    let mut running_shot = false;
    loop {
        let v = js(
            &client,
            "return [document.getElementById('job-id').textContent, document.getElementById('job-state').textContent,
                     document.getElementById('report-box').hidden, document.getElementById('figures').querySelectorAll('img').length,
                     document.getElementById('results').tBodies[0].rows.length];",
        )
        .await;
        if v[0] == "c0003"
            && v[1] == "running"
            && !running_shot
            && v[3].as_u64().unwrap_or(0) > 0
            && v[4].as_u64().unwrap_or(0) >= 2
        {
            shoot(&client, "laptop-paper-running").await;
            running_shot = true;
        }
        if v[0] == "c0003" && v[2] == false {
            break;
        }
        assert!(
            v[1] != "failed",
            "the paper campaign failed in the page: {v}"
        );
        assert!(
            paper_started.elapsed() < GIVE_UP,
            "the paper campaign did not finish in the page: {v}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    shoot(&client, "laptop-paper-report").await;
    let paper_report = js(&client, "return document.getElementById('report').srcdoc;").await;
    assert!(
        paper_report
            .as_str()
            .unwrap_or("")
            .contains("Lab report: paper"),
        "the paper campaign's report is shown"
    );
    let log = client.issue_cmd(BrowserLog).await;
    client.close().await.unwrap();

    assert!(progress_seen, "the page showed the running step");
    assert!(
        plots_seen >= 4,
        "the page showed the figures of every robot trial (saw {plots_seen})"
    );
    assert!(
        answered.len() >= 5,
        "prompts answered in the page: {answered:?}"
    );
    assert!(
        phone_prompt_shot && phone_figures_shot,
        "the phone width was seen with a prompt and figures"
    );
    assert!(
        slope_answers >= 1,
        "a question was answered, not only instructions"
    );
    assert!(
        answered.iter().any(|(t, _)| t.contains("Hold the robot")),
        "{answered:?}"
    );
    let rows = results.as_array().unwrap();
    assert!(
        rows.iter()
            .any(|r| r.as_str().unwrap_or("").contains("closed-loop")),
        "results per condition: {results}"
    );
    assert!(
        report.as_str().unwrap_or("").contains("console-rehearsal"),
        "the report of the campaign is shown"
    );
    assert_eq!(errors, serde_json::json!([]), "the page noted errors");
    // Chromedriver's log of the page's console: no errors at all (a
    // resource refused by the page's policy or a failed request shows here).
    match log {
        Ok(entries) => {
            let severe: Vec<&Value> = entries
                .as_array()
                .map(|a| a.iter().filter(|e| e["level"] == "SEVERE").collect())
                .unwrap_or_default();
            assert!(severe.is_empty(), "the browser's console: {severe:?}");
        }
        Err(e) => panic!("chromedriver's browser log could not be read: {e}"),
    }

    // The journal has every answer, where it came from and when.
    let (_, job) = get(&format!("{}/campaigns/c0001", d.url));
    assert_eq!(job["state"], "finished", "{job}");
    let dir = PathBuf::from(job["run_dir"].as_str().unwrap());
    let journal = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap();
    let journaled: Vec<Value> = journal
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| e["event"]["type"] == "operator_answered")
        .map(|e| e["event"].clone())
        .collect();
    assert_eq!(journaled.len(), answered.len(), "{journaled:?}");
    for (entry, (text, choice)) in journaled.iter().zip(&answered) {
        assert_eq!(entry["prompt"], text.as_str());
        assert_eq!(entry["answer"], choice.as_str());
        assert_eq!(entry["source"], "browser");
        assert!(
            entry["closed_utc"]
                .as_str()
                .is_some_and(|t| t.ends_with('Z'))
        );
    }
    let (_, second) = get(&format!("{}/campaigns/c0002", d.url));
    assert_eq!(second["state"], "cancelled", "{second}");
    let dir = PathBuf::from(second["run_dir"].as_str().unwrap());
    let journal = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap();
    let stop = journal
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .find(|e| e["event"]["type"] == "interrupted")
        .expect("the cancelled run journals its interruption");
    assert_eq!(stop["event"]["robot_stopped"], true, "{stop}");
    log_lines.push(format!(
        "console: {} prompts answered in the page, every one journaled with source \"browser\"; a campaign cancelled from a prompt (robot stopped); protocols/paper.toml run from the page to its report",
        answered.len()
    ));
    for line in &log_lines {
        eprintln!("{line}");
    }
    std::fs::write(shots().join("console.log"), log_lines.join("\n") + "\n").unwrap();
    drop(d);
    std::fs::remove_dir_all(runs).ok();
}
