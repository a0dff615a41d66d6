//! Benchmark (issue 8): rig's tail–body model against the same equations in
//! SciPy (`benches/scipy_model.py`, `solve_ivp` with DOP853), at matched
//! accuracy. Both must land within a relative 1e-6 of rig's result at a
//! 1 µs step (SciPy's own rtol-1e-13 result is printed beside it, to show
//! the two codes integrate the same equations); each side then runs at its
//! cheapest setting that meets that, and the medians are compared, in one
//! run. Trials: the 150 ms free-fall flick, and the 150 ms flick sliding on
//! mu = 0.2. The Python interpreter is `RIG_PYTHON` (benches/run.sh makes a
//! venv with SciPy) or `python3`.

use rig_campaign::load_robot;
use rig_model::studies::{Flick, tail_flick};
use rig_model::{Ground, RobotParams};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

const TOLERANCE: f64 = 1e-6;
const DEG: f64 = std::f64::consts::PI / 180.0;

fn rate(p: &RobotParams, mu: f64, step: f64) -> f64 {
    let mut flick = Flick::paper(p);
    flick.integration = rig_model::Integration::Fixed(step);
    tail_flick(p, &Ground::coulomb(mu), &flick).mean_yaw_rate / DEG
}

fn median_seconds(repeats: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0], t[t.len() - 1])
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot_file = root.join("fixtures/robots/taylroach.toml");
    let p = load_robot(&robot_file, None).expect("fixture").params;
    // The friction trial must slide from the first instant, as the SciPy
    // side assumes (it has no stick phase): mu = 0.1 is below where the
    // calibrated robot's tail can still break its body loose (about 0.17).
    let trials = [("free_fall", 0.0), ("friction_0.1", 0.1)];
    let mut rig = Vec::new();
    for (name, mu) in trials {
        let reference = rate(&p, mu, 1e-6);
        let step = [1e-3, 5e-4, 2.5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5, 5e-6]
            .into_iter()
            .find(|&h| (rate(&p, mu, h) - reference).abs() <= TOLERANCE * reference.abs())
            .unwrap_or(1e-6);
        let value = rate(&p, mu, step);
        // Each sample times 20 flicks: one flick is tens of microseconds,
        // too short to time alone against the machine's noise.
        let batch = 20;
        let (median, lo, hi) = median_seconds(if full { 51 } else { 3 }, || {
            for _ in 0..batch {
                std::hint::black_box(rate(&p, mu, step));
            }
        });
        let (median, lo, hi) = (
            median / f64::from(batch),
            lo / f64::from(batch),
            hi / f64::from(batch),
        );
        rig.push((name, mu, reference, step, value, median, lo, hi));
    }
    let python = std::env::var("RIG_PYTHON").unwrap_or_else(|_| "python3".into());
    let output = Command::new(&python)
        .arg(root.join("benches/scipy_model.py"))
        .arg(&robot_file)
        .arg(TOLERANCE.to_string())
        .arg(rig[0].2.to_string())
        .arg(rig[1].2.to_string())
        .output();
    let scipy: Option<serde_json::Value> = output
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| serde_json::from_slice(&o.stdout).ok());
    println!(
        "rig's model against SciPy at matched accuracy (within {TOLERANCE:e} relative of rig at a 1 µs step)"
    );
    let Some(scipy) = scipy else {
        println!("SciPy not available to {python}: run benches/run.sh, which installs it");
        return;
    };
    println!(
        "SciPy {} (numpy {}), solve_ivp {}, atol = rtol / 1000",
        scipy["scipy"].as_str().unwrap_or("?"),
        scipy["numpy"].as_str().unwrap_or("?"),
        scipy["method"].as_str().unwrap_or("?")
    );
    println!(
        "trial          reference (rig 1 µs)  SciPy rtol 1e-13     rig step   rig result           rig median   SciPy rtol  SciPy result         SciPy median   SciPy / rig"
    );
    let mut slowest_ratio = f64::INFINITY;
    for (name, _mu, reference, step, value, median, lo, hi) in &rig {
        let s = &scipy[*name];
        let Some(s_median) = s["median_s"].as_f64() else {
            println!(
                "{name}: SciPy found no setting within the tolerance ({}): no ratio, so the target counts as missed",
                s["error"]
            );
            slowest_ratio = 0.0;
            continue;
        };
        let ratio = s_median / median;
        slowest_ratio = slowest_ratio.min(ratio);
        println!(
            "{name:<14} {reference:<21.12} {:<20.12} {:>5.0} µs   {value:<20.12} {:>7.3} ms   {:>9.0e}   {:<20.12} {:>9.3} ms   {ratio:>8.0}x",
            s["reference_deg_s"].as_f64().unwrap_or(f64::NAN),
            step * 1e6,
            median * 1e3,
            s["rtol"].as_f64().unwrap_or(f64::NAN),
            s["result_deg_s"].as_f64().unwrap_or(f64::NAN),
            s_median * 1e3,
        );
        println!(
            "{:<14} rig spread {:.3}-{:.3} ms (batches of 20); SciPy spread {:.3}-{:.3} ms",
            "",
            lo * 1e3,
            hi * 1e3,
            s["min_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
            s["max_s"].as_f64().unwrap_or(f64::NAN) * 1e3
        );
    }
    println!("SUMMARY model_speedup_vs_scipy={slowest_ratio:.0} target=50");
}
