//! Acceptance limits and JUnit results (issue 17), end to end: a campaign
//! that states a limit of every kind, each one held, exits 0; the same
//! campaign with each limit set so the twin cannot hold it exits 1 and
//! names every breach; both through `rig run` and through the daemon, whose
//! job carries the same exit code. The JUnit file `--junit` writes is
//! validated against the Jenkins JUnit schema CI systems read (with the
//! interop environment's xmlschema; skipped, and said so, without it, and a
//! failure under `.ci/run`'s `RIG_REQUIRE_INTEROP=1`).
//!
//! The bounds of the held campaign are not tolerances on the model: each is
//! what the fixtures state (the motor file's plateau and no-load speed,
//! which a dyno sweep's 95 % interval must contain) or a physical bound the
//! twin must keep whatever its calibration (a settling time shorter than
//! the hold, a friction coefficient between a plain slide and a climb). The
//! breached campaign's bounds are ones no run can meet (a settling time of
//! 1 ms, a fit residual of zero on noisy readings), so the test fails if a
//! limit is not checked or its result not acted on.

mod common;
use common::daemon::*;
use common::*;

use rig_campaign::record::LimitChecked;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The protocols both campaigns run, each followed by `{NAME}` where its
/// limits go.
const PROTOCOLS: &str = r#"
[[protocol]]
kind = "dyno-sweep"
name = "motor"
torque_unit = "N.mm"
speed_points_rpm = [300, 1200, 2100, 3000]
torque_points = [0.64, 0.46, 0.28, 0.10]
settle_s = 1.5
readings_per_point = 10
reading_interval_s = 0.05
ramp_rate_rpm_s = 10000
{motor}
[[protocol]]
kind = "free-fall"
name = "free-fall"
trials = 4
actuation_s = 0.15
tail_reset_deg = 125
{free-fall}
[[protocol]]
kind = "open-loop-battery"
name = "open-loop"
leg_hz = [0]
trials = 3
run_s = 1.0
actuation_s = 0.15
tail_reset_deg = 125
{open-loop}
[[protocol]]
kind = "tail-step"
name = "tail-step"
trials = 2
step_from_deg = 0
step_deg = 90
hold_s = 1.5
{tail-step}
[[protocol]]
kind = "slope-friction"
name = "slope"
leg_hz = [0]
repeats = 1
tolerance_deg = 1
max_angle_deg = 40
run_s = 1.0
{slope}
[[protocol]]
kind = "closed-loop-battery"
name = "closed-loop"
commands_deg = [60]
trials = 10
leg_hz = [10]
run_s = 1.0
control_s = 0.33
tail_reset_deg = 125
{closed-loop}
[[protocol]]
kind = "turn-path"
name = "turn-path"
methods = ["tail-closed-loop"]
trials = 5
actuation_s = 0.22
{turn-path}
"#;

/// Limits every one of which the twin holds, and why.
const HELD: &[(&str, &str)] = &[
    (
        "motor",
        r#"
[[protocol.limit]]
statistic = "plateau_torque_mn_m"
contains = 0.70
why = "the motor file's plateau"
[[protocol.limit]]
statistic = "no_load_speed_rpm"
contains = 21000
why = "the motor file's no-load speed"
[[protocol.limit]]
statistic = "knee_speed_rpm"
min = 300
max = 21000
why = "a knee between the slowest point and no load"
[[protocol.limit]]
statistic = "fit_residual_mn_m"
max = 0.05
why = "the fit follows readings whose noise is a few µN·m"
"#,
    ),
    (
        "free-fall",
        r#"
[[protocol.limit]]
statistic = "interval"
min = 0
why = "the tail turns the body the way it swings"
[[protocol.limit]]
statistic = "sd"
max = 100
[[protocol.limit]]
statistic = "trials"
min = 4
[[protocol.limit]]
statistic = "complete"
min = 1
"#,
    ),
    (
        "open-loop",
        r#"
[[protocol.limit]]
statistic = "interval"
leg_hz = 0
min = 0
why = "the tail turns the body the way it swings"
"#,
    ),
    (
        "tail-step",
        r#"
[[protocol.limit]]
statistic = "mean"
max = 1.5
why = "settles within the 1.5 s hold"
"#,
    ),
    (
        "slope",
        r#"
[[protocol.limit]]
statistic = "mean"
leg_hz = 0
min = 0.05
max = 0.84
why = "a still robot holds on a little slope and slides before 40°"
"#,
    ),
    (
        "closed-loop",
        r#"
max_rms_error_deg = 10
[[protocol.limit]]
statistic = "rms"
command_deg = 60
max = 10
[[protocol.limit]]
statistic = "stop_hits"
max = 0
why = "a 60° turn fits the tail's range"
"#,
    ),
    (
        "turn-path",
        r#"
[[protocol.limit]]
statistic = "mean"
field = "slowdown_pct"
method = "tail-closed-loop"
max = 50
[[protocol.limit]]
statistic = "interval"
field = "radius_cm"
min = 0
max = 100
why = "a turn on the spot or within a metre"
"#,
    ),
];

/// The same kinds of limit, each set so that no run could hold it.
const BREACHED: &[(&str, &str)] = &[
    (
        "motor",
        r#"
[[protocol.limit]]
statistic = "plateau_torque_mn_m"
contains = 7.0
[[protocol.limit]]
statistic = "no_load_speed_rpm"
max = 100
[[protocol.limit]]
statistic = "knee_speed_rpm"
min = 1000000
[[protocol.limit]]
statistic = "fit_residual_mn_m"
max = 0
"#,
    ),
    (
        "free-fall",
        r#"
[[protocol.limit]]
statistic = "interval"
contains = -447
[[protocol.limit]]
statistic = "sd"
max = 0
[[protocol.limit]]
statistic = "trials"
max = 3
[[protocol.limit]]
statistic = "complete"
max = 0.5
"#,
    ),
    (
        "open-loop",
        r#"
[[protocol.limit]]
statistic = "interval"
leg_hz = 0
max = 0
"#,
    ),
    (
        "tail-step",
        r#"
[[protocol.limit]]
statistic = "mean"
max = 0.001
"#,
    ),
    (
        "slope",
        r#"
[[protocol.limit]]
statistic = "mean"
min = 5
"#,
    ),
    (
        "closed-loop",
        r#"
max_rms_error_deg = 0.01
[[protocol.limit]]
statistic = "rms"
command_deg = 60
min = 1000
[[protocol.limit]]
statistic = "stop_hits"
min = 1
"#,
    ),
    (
        "turn-path",
        r#"
[[protocol.limit]]
statistic = "mean"
field = "slowdown_pct"
min = 99
[[protocol.limit]]
statistic = "interval"
field = "radius_cm"
max = 0
"#,
    ),
];

/// Checks each campaign makes on its protocols: one per limit, each on one
/// condition (`max_rms_error_deg` is one of them). The claims add one check
/// per claim they name.
const PROTOCOL_CHECKS: usize = 16;

/// A campaign file in `dir` with these limits and this claim limit.
fn campaign(dir: &Path, name: &str, limits: &[(&str, &str)], claims: &str) -> PathBuf {
    let mut body = PROTOCOLS.to_string();
    for (protocol, text) in limits {
        body = body.replace(&format!("{{{protocol}}}"), text);
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!("name = \"{name}\"\nseed = 17\n{body}\n[[limit]]\nclaims = {claims}\n"),
    )
    .unwrap();
    path
}

/// The held campaign: its claims limit names claims a 60° battery and a
/// tail turn on the run measure and the twin meets.
fn held(dir: &Path) -> PathBuf {
    campaign(
        dir,
        "limits-held",
        HELD,
        r#"["vb-60-deadband", "fig15-no-slowdown"]"#,
    )
}

/// The breached campaign: it asks every held-out prediction to be
/// consistent, and a campaign this short measures few of them.
fn breached(dir: &Path) -> PathBuf {
    campaign(dir, "limits-breached", BREACHED, r#""predictions""#)
}

/// The checks a run journaled.
fn checks(dir: &Path) -> Vec<LimitChecked> {
    journal(dir).limit_checks().into_iter().cloned().collect()
}

/// `<failure` elements in a JUnit file.
fn failures(xml: &str) -> usize {
    xml.matches("<failure ").count()
}

/// Validate a JUnit file against junit-10.xsd, or say why it could not be.
fn validate_junit(test: &str, file: &Path) {
    let schema = PathBuf::from(ROOT).join("target/interop/junit-10.xsd");
    let Some(python) = python_or_skip(test, "xmlschema") else {
        return;
    };
    if !schema.exists() {
        skip_or_fail(
            test,
            &format!(
                "{} does not exist; run scripts/interop/setup.sh",
                schema.display()
            ),
        );
        return;
    }
    let out = std::process::Command::new(python)
        .arg(PathBuf::from(ROOT).join("scripts/interop/validate_junit.py"))
        .arg(&schema)
        .arg(file)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    println!("{said}");
    assert!(
        out.status.success(),
        "{} is not valid JUnit: {said}",
        file.display()
    );
}

/// `rig run FILE --out DIR/runs --junit DIR/junit.xml`: exit code, output,
/// and the JUnit file's path.
fn run_with_junit(dir: &Path, file: &Path) -> (i32, String, String, PathBuf) {
    let junit = dir.join("junit.xml");
    let (code, stdout, stderr) = rig(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.join("runs").to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    (code, stdout, stderr, junit)
}

#[test]
fn a_campaign_inside_every_limit_exits_0_and_journals_each_check() {
    let dir = scratch("limits-held");
    let (code, stdout, stderr, junit) = run_with_junit(&dir, &held(&dir));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let run = only_dir(&dir.join("runs"));
    let checks = checks(&run);
    assert_eq!(checks.len(), PROTOCOL_CHECKS + 2, "{checks:#?}");
    for c in &checks {
        assert!(c.passed, "{c:#?}");
        let said = if c.protocol.is_some() {
            "within the limit"
        } else {
            ": consistent"
        };
        assert!(c.message.contains(said), "{c:#?}");
    }
    // Every number a trial gave beside its result is one a limit's field
    // may name: the list the campaign file is checked against is whole.
    for t in journal(&run).trials() {
        for name in t.extra.keys() {
            assert!(
                rig_campaign::results::extra_fields(&t.kind).contains(&name.as_str()),
                "{} trials give {name}, not in rig_campaign::results::extra_fields",
                t.kind
            );
        }
    }
    // max_rms_error_deg is a limit like the others.
    assert!(
        checks
            .iter()
            .any(|c| c.why.as_deref() == Some("max_rms_error_deg") && c.limit == "rms <= 10"),
        "{checks:#?}"
    );
    let n = checks.len();
    assert!(
        stdout.contains(&format!("limits: {n} checked, {n} held, 0 outside")),
        "{stdout}"
    );
    assert!(!stderr.contains("outside its limit"), "{stderr}");

    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("## Acceptance limits"), "{report}");
    let table = std::fs::read_to_string(run.join("tables/limits.csv")).unwrap();
    assert_eq!(table.lines().count(), n + 1, "{table}");

    let xml = std::fs::read_to_string(&junit).unwrap();
    let limits_suite = xml
        .split("<testsuite ")
        .find(|s| s.starts_with("name=\"limits-held: limits\""))
        .expect("a suite of the limits");
    assert_eq!(limits_suite.matches("<testcase ").count(), n);
    assert_eq!(failures(limits_suite), 0, "{limits_suite}");
    validate_junit("a_campaign_inside_every_limit_exits_0", &junit);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_campaign_outside_every_limit_exits_1_and_names_each_breach() {
    let dir = scratch("limits-breached");
    let (code, stdout, stderr, junit) = run_with_junit(&dir, &breached(&dir));
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    let run = only_dir(&dir.join("runs"));
    let checks = checks(&run);
    let (on_protocols, on_claims): (Vec<_>, Vec<_>) =
        checks.iter().partition(|c| c.protocol.is_some());
    assert_eq!(on_protocols.len(), PROTOCOL_CHECKS, "{checks:#?}");
    assert!(on_protocols.iter().all(|c| !c.passed), "{checks:#?}");
    assert!(
        on_claims
            .iter()
            .any(|c| !c.passed && c.message.contains("not measured")),
        "predictions this campaign does not measure are not consistent: {on_claims:#?}"
    );
    let failed: Vec<_> = checks.iter().filter(|c| !c.passed).collect();
    for c in &failed {
        assert!(
            c.message.contains("outside the limit") || c.protocol.is_none(),
            "{c:#?}"
        );
        assert!(
            stderr.contains(&c.message),
            "{}\nnot in\n{stderr}",
            c.message
        );
    }
    assert_eq!(
        stderr.matches("rig run: outside its limit: ").count(),
        failed.len(),
        "{stderr}"
    );
    let (n, f) = (checks.len(), failed.len());
    assert!(
        stdout.contains(&format!("limits: {n} checked, {} held, {f} outside", n - f)),
        "{stdout}"
    );
    // Each message says what was measured and what was allowed.
    let tail_step = checks
        .iter()
        .find(|c| c.protocol.as_deref() == Some("tail-step"));
    let tail_step = tail_step.expect("the tail step's check");
    assert!(
        tail_step
            .message
            .contains("outside the limit: at most 0.001 s"),
        "{tail_step:#?}"
    );
    assert!(tail_step.value.is_some_and(|v| v > 0.001), "{tail_step:#?}");
    // Nothing taken is lost for being outside a limit.
    assert_eq!(journal(&run).trials().len(), 4 + 3 + 2 + 1 + 10 + 5);

    let xml = std::fs::read_to_string(&junit).unwrap();
    let limits_suite = xml
        .split("<testsuite ")
        .find(|s| s.starts_with("name=\"limits-breached: limits\""))
        .expect("a suite of the limits");
    assert_eq!(failures(limits_suite), f, "{limits_suite}");
    assert!(limits_suite.contains("outside the limit: at most 0.001 s"));
    validate_junit("a_campaign_outside_every_limit_exits_1", &junit);

    // `rig report` judges the journaled checks again: exit 1, the same file.
    let again = dir.join("again.xml");
    let (code, stdout, stderr) = rig(&[
        "report",
        run.to_str().unwrap(),
        "--junit",
        again.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert_eq!(std::fs::read_to_string(&again).unwrap(), xml);

    // A JUnit file inside the run would overwrite its files: refused, the
    // journal untouched.
    let journal_file = run.join("journal.jsonl");
    let before = std::fs::read(&journal_file).unwrap();
    let (code, _, stderr) = rig(&[
        "report",
        run.to_str().unwrap(),
        "--junit",
        journal_file.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("inside the run directory"), "{stderr}");
    assert_eq!(std::fs::read(&journal_file).unwrap(), before);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_daemon_sets_the_exit_code_of_a_job_by_its_limits() {
    let dir = scratch("limits-daemon");
    let d = daemon(&dir.join("runs"), &["--allow", dir.to_str().unwrap()]);
    let mut ids = Vec::new();
    for file in [held(&dir), breached(&dir)] {
        let (status, job) = post(
            &format!("{}/campaigns", d.url),
            json!({"campaign": file.to_str().unwrap()}),
        );
        assert_eq!(status, 201, "{job}");
        ids.push(job["id"].as_str().unwrap().to_string());
    }
    let mut jobs = Vec::new();
    wait_for("both jobs to finish", Duration::from_secs(300), || {
        jobs = ids
            .iter()
            .map(|id| get(&format!("{}/campaigns/{id}", d.url)).1)
            .collect();
        jobs.iter()
            .all(|j| j["state"] == "finished" || j["state"] == "failed")
    });
    assert_eq!(jobs[0]["exit_code"], 0, "{}", jobs[0]);
    assert_eq!(jobs[1]["exit_code"], 1, "{}", jobs[1]);
    for (job, held) in jobs.iter().zip([true, false]) {
        let run = PathBuf::from(job["run_dir"].as_str().expect("a run directory"));
        let checks: Vec<_> = checks(&run)
            .into_iter()
            .filter(|c| c.protocol.is_some())
            .collect();
        assert_eq!(checks.len(), PROTOCOL_CHECKS, "{job}");
        assert!(checks.iter().all(|c| c.passed == held), "{checks:#?}");
    }
    std::fs::remove_dir_all(dir).ok();
}
