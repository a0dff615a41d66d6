//! `rig model …` end to end: the built binary on the shipped TAYLRoACH
//! fixture, checked for the model's own physics (momentum, monotone
//! friction curves, interior optima with diminishing returns), plus
//! snapshots of the tables a researcher reads. How close the model comes to
//! the paper's own model figures is a verdict of the report, not a test: the
//! fixture is calibrated on measurements, not on those figures.

mod common;
use common::*;

use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let (code, stdout, stderr) = rig(&all);
    assert_eq!(code, 0, "{stderr}");
    serde_json::from_str(&stdout).expect("valid JSON")
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn freefall_turns_the_body_and_conserves_momentum() {
    let v = json(&["model", "freefall"]);
    assert_eq!(num(&v, "duration_s"), 0.15);
    let rate = num(&v, "mean_yaw_rate_deg_s");
    assert!(rate > 0.0, "mean yaw rate {rate} °/s");
    let drift = num(&v, "angular_momentum_drift");
    assert!(drift < 1e-6, "drift {drift}");
    let travel = num(&v, "tail_travel_deg");
    assert!(travel > 0.0 && travel <= 265.0, "travel {travel}");
}

#[test]
fn friction_sweep_has_tail_and_legs_cross() {
    let v = json(&["model", "friction"]);
    let cross = &v["crossover"];
    let mu = num(cross, "mu");
    let rate = num(cross, "yaw_rate_deg_s");
    assert!(mu > 0.0 && mu < 0.5, "crossover at mu = {mu}");
    assert!(rate > 0.0, "crossover at {rate} °/s");
    let points = v["points"].as_array().unwrap();
    let at = |mu: f64| {
        points
            .iter()
            .find(|p| (num(p, "mu") - mu).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no point at mu = {mu}"))
    };
    // Past the crossover the legs beat the tail; without friction the legs
    // cannot turn the robot at all.
    assert!(num(at(0.5), "tail_deg_s") < num(at(0.5), "legs_deg_s"));
    assert_eq!(num(at(0.0), "legs_deg_s"), 0.0);
    // Tail falls and legs rise monotonically with friction.
    for w in points.windows(2) {
        assert!(num(&w[1], "tail_deg_s") <= num(&w[0], "tail_deg_s"));
        assert!(num(&w[1], "legs_deg_s") >= num(&w[0], "legs_deg_s"));
    }
}

/// The normalized curve rises with shrinking steps to an interior optimum,
/// then falls: diminishing returns.
fn assert_diminishing_returns_with_interior_optimum(points: &[Value], key: &str, optimum: f64) {
    let xs: Vec<f64> = points.iter().map(|p| num(p, key)).collect();
    let ys: Vec<f64> = points.iter().map(|p| num(p, "normalized")).collect();
    assert!(
        optimum > xs[0] && optimum < xs[xs.len() - 1],
        "optimum {optimum} at an end"
    );
    let best = ys.iter().cloned().fold(f64::MIN, f64::max);
    assert!(
        best <= 1.0 + 1e-12 && best > 0.99,
        "normalized to the optimum: {best}"
    );
    assert!(
        ys[0] < best,
        "the smallest value is below the optimum: {}",
        ys[0]
    );
    assert!(
        *ys.last().unwrap() < best,
        "the far end is past the optimum"
    );
    // Slopes on the rising side shrink (on a uniform stretch of the grid).
    let rising: Vec<usize> = (1..xs.len()).filter(|&i| xs[i] <= optimum).collect();
    let slopes: Vec<f64> = rising
        .iter()
        .map(|&i| (ys[i] - ys[i - 1]) / (xs[i] - xs[i - 1]))
        .collect();
    for w in slopes.windows(2).skip(1) {
        assert!(w[1] <= w[0] * 1.0001 + 1e-9, "slopes grow: {slopes:?}");
    }
}

#[test]
fn tail_mass_study_shows_an_interior_optimum() {
    let v = json(&["model", "tail-mass"]);
    let optimum = num(&v, "optimum_g");
    assert_diminishing_returns_with_interior_optimum(
        v["points"].as_array().unwrap(),
        "tail_mass_g",
        optimum,
    );
    let at_design = num(&v, "fraction_at_design");
    assert!(at_design > 0.5 && at_design <= 1.0, "{at_design}");
}

#[test]
fn tail_length_study_shows_an_interior_optimum() {
    let v = json(&["model", "tail-length"]);
    let optimum = num(&v, "optimum_cm");
    assert_diminishing_returns_with_interior_optimum(
        v["points"].as_array().unwrap(),
        "tail_length_cm",
        optimum,
    );
    let gain = num(&v, "gain_when_doubled");
    assert!(gain > 0.0, "doubling from 10.2 cm still helps: {gain}");
}

#[test]
fn tables_set_the_papers_statements_beside_the_model() {
    let (code, mass, _) = rig(&["model", "tail-mass"]);
    assert_eq!(code, 0);
    assert!(mass.contains("optimum end mass (g)"));
    assert!(mass.contains("share of the optimum at 4.0 g"));
    assert!(mass.contains("friction: mu = 0"));
    let (_, length, _) = rig(&["model", "tail-length"]);
    assert!(length.contains("share of the optimum at 10.2 cm"));
    assert!(length.contains("gain from doubling to 20.4 cm"));
    insta::assert_snapshot!("freefall_table", rig(&["model", "freefall"]).1);
    insta::assert_snapshot!("friction_table", rig(&["model", "friction"]).1);
}

#[test]
fn motor_override_changes_the_result() {
    let dir = std::env::temp_dir().join(format!("rig-motor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let weak = dir.join("weak.toml");
    std::fs::write(
        &weak,
        "name = \"weak\"\n[curve]\nplateau_torque_mNm = 0.4\nknee_speed_rpm = 3450\nno_load_speed_rpm = 23000\n",
    )
    .unwrap();
    let stock = num(&json(&["model", "freefall"]), "mean_yaw_rate_deg_s");
    let weak = num(
        &json(&["model", "freefall", "--motor", weak.to_str().unwrap()]),
        "mean_yaw_rate_deg_s",
    );
    assert!(weak < stock * 0.9, "weaker motor {weak} vs {stock}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_robot_file_is_one_clear_line_and_exit_2() {
    let dir = std::env::temp_dir().join(format!("rig-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/robots/taylroach.toml"),
    )
    .unwrap()
    .replace("length_cm = 10.2", "length_cm = -10.2")
    .replace(
        "../motors/",
        &format!("{}/fixtures/motors/", env!("CARGO_MANIFEST_DIR")),
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, &text).unwrap();
    let (code, stdout, stderr) = rig(&["model", "freefall", "--robot", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stdout.is_empty());
    let line = text.lines().position(|l| l.contains("-10.2")).unwrap() + 1;
    assert!(
        stderr.contains(&format!(
            "bad.toml:{line}:13: tail.length_cm = -10.2 is out of range"
        )),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(!stderr.contains("panicked"));
    std::fs::remove_dir_all(dir).ok();
}
