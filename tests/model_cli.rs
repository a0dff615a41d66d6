//! `rig model …` end to end: the built binary on the shipped TAYLRoACH
//! fixture, checked against the paper's model figures (issue 2's targets),
//! plus snapshots of the tables a researcher reads.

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
fn freefall_matches_the_papers_model_and_conserves_momentum() {
    let v = json(&["model", "freefall"]);
    assert_eq!(num(&v, "duration_s"), 0.15);
    let rate = num(&v, "mean_yaw_rate_deg_s");
    assert!(
        (rate - 530.0).abs() <= 53.0,
        "mean yaw rate {rate} °/s, paper 530 ± 10 %"
    );
    let drift = num(&v, "angular_momentum_drift");
    assert!(drift < 1e-6, "drift {drift}");
    let travel = num(&v, "tail_travel_deg");
    assert!(travel > 0.0 && travel <= 265.0, "travel {travel}");
}

#[test]
fn friction_sweep_crosses_where_the_paper_says() {
    let v = json(&["model", "friction"]);
    let cross = &v["crossover"];
    let mu = num(cross, "mu");
    let rate = num(cross, "yaw_rate_deg_s");
    assert!((0.18..=0.26).contains(&mu), "crossover at mu = {mu}");
    assert!(
        (rate - 240.0).abs() <= 36.0,
        "crossover at {rate} °/s, paper 240 ± 15 %"
    );
    let points = v["points"].as_array().unwrap();
    let at = |mu: f64| {
        points
            .iter()
            .find(|p| (num(p, "mu") - mu).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no point at mu = {mu}"))
    };
    assert!(num(at(0.5), "tail_deg_s") <= 30.0);
    let legs = num(at(0.5), "legs_deg_s");
    assert!((legs - 540.0).abs() <= 54.0, "legs at 0.5: {legs}");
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
    assert!(ys[0] < 0.5 * best, "small values do much worse: {}", ys[0]);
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
