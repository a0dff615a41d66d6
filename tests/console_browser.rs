//! Spike (issue 19): headless Chromium, driven through chromedriver by a
//! WebDriver client, reads a page the daemon serves on loopback. Skips, and
//! says why, when chromedriver is not installed; fails then under
//! `RIG_REQUIRE_BROWSER=1`, which `.ci/run` sets after installing it.

mod common;
use common::daemon::*;

use std::process::{Command, Stdio};
use std::time::Duration;

#[tokio::test]
async fn headless_chromium_reads_a_page_from_the_daemon() {
    let Ok(driver_path) = which("chromedriver") else {
        let why = "chromedriver is not installed (scripts/browser/setup.sh installs it)";
        assert!(
            std::env::var_os("RIG_REQUIRE_BROWSER").is_none(),
            "RIG_REQUIRE_BROWSER is set but {why}"
        );
        eprintln!("SKIPPED: {why}");
        return;
    };
    let runs = std::env::temp_dir().join(format!("rig-browser-{}", std::process::id()));
    let d = daemon(&runs, &[]);
    let port = 9515 + (std::process::id() % 1000) as u16;
    let mut driver = Command::new(driver_path)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        serde_json::json!({"args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1366,768"]}),
    );
    let client =
        fantoccini::ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps)
            .connect(&format!("http://127.0.0.1:{port}"))
            .await;
    let client = match client {
        Ok(c) => c,
        Err(e) => {
            let _ = driver.kill();
            let _ = driver.wait();
            panic!("chromedriver: {e}");
        }
    };
    client.goto(&format!("{}/health", d.url)).await.unwrap();
    let body = client
        .find(fantoccini::Locator::Css("body"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let png = client.screenshot().await.unwrap();
    client.close().await.unwrap();
    let _ = driver.kill();
    let _ = driver.wait();
    assert!(body.contains("ok") || body.contains("status"), "{body}");
    assert!(png.len() > 1000);
    std::fs::remove_dir_all(runs).ok();
}

fn which(name: &str) -> Result<std::path::PathBuf, ()> {
    std::env::var_os("PATH")
        .and_then(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(name))
                .find(|f| f.is_file())
        })
        .ok_or(())
}
