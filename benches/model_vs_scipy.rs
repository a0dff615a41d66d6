//! Benchmark (issues 8 and 18): rig's tail–body model against the same
//! equations in the tools a lab would pick instead, side by side in one run:
//! C with GSL's adaptive Runge–Kutta drivers (`benches/gsl_model.c`, the
//! fastest of rkf45, rkck and rk8pd), SciPy `odeint` (LSODA) with a
//! numba-compiled right-hand side (`benches/numba_model.py`), and SciPy
//! `solve_ivp` (DOP853) with a plain Python one (`benches/scipy_model.py`).
//!
//! The accuracy rule is the same for all: the mean yaw rate of the flick
//! within 1e-6 (relative) of rig's own answer at rtol 1e-12 (each tool's own
//! high-accuracy answer is printed beside it, to show the four integrate one
//! system). Each runs at its loosest tolerance that meets the rule. Rounds
//! are interleaved (rig, GSL, numba, solve_ivp, then again), so a change in
//! the machine's load falls on all of them; min, median and max over the
//! rounds are printed, with the load average before and after.
//!
//! Trials: the paper's 150 ms flick in free fall, and the same flick sliding
//! on mu = 0.1 (below where the calibrated robot's tail can still break its
//! body loose, so it slides from the first instant, as the other codes
//! assume: they have no stick phase). `benches/run.sh` installs SciPy and
//! numba into target/scipy-venv and builds the C program against Debian's
//! libgsl-dev; without them this prints what is missing and the ratios that
//! need them count as missed.

use rig_campaign::load_robot;
use rig_model::ode::Tolerance;
use rig_model::params::GRAVITY;
use rig_model::{Ground, Inputs, Integration, RobotParams, Simulator, State};
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

const TOLERANCE: f64 = 1e-6;
const DEG: f64 = std::f64::consts::PI / 180.0;
const TRIALS: [(&str, f64); 2] = [("free_fall", 0.0), ("friction_0.1", 0.1)];
const FULL: Inputs = Inputs {
    tail_effort: 1.0,
    body_moment: 0.0,
};

/// The flick's mean yaw rate, °/s in the turn's direction, by rig's
/// adaptive integration at `rtol` (atol = rtol / 1000, as for the others).
fn flick(p: &RobotParams, mu: f64, rtol: f64) -> f64 {
    let start = State::at_rest(p, 0.0, p.tail.stop_max);
    let tolerance = Tolerance {
        rtol,
        atol: rtol * 1e-3,
    };
    let mut sim = Simulator::with_integration(*p, start, Integration::Adaptive(tolerance));
    sim.advance(0.150, &FULL, &Ground::coulomb(mu));
    -sim.state().theta / 0.150 / DEG
}

/// The loosest of a ladder of tolerances whose answer meets the rule.
fn loosest(meets: impl Fn(f64) -> bool) -> Option<f64> {
    [
        1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 1e-10, 1e-11,
        1e-12,
    ]
    .into_iter()
    .find(|&r| meets(r))
}

/// Seconds per flick over one batch.
fn time_batch(batch: usize, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    for _ in 0..batch {
        f();
    }
    start.elapsed().as_secs_f64() / batch as f64
}

fn spread(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[0], v[v.len() / 2], v[v.len() - 1])
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// The parameters the other codes take, in their order.
fn parameters(p: &RobotParams) -> Vec<String> {
    [
        p.motor.plateau_torque,
        p.motor.knee_speed,
        p.motor.no_load_speed,
        p.torque_gain(),
        p.gear_ratio,
        p.reduced_mass(),
        p.body_half_length,
        p.tail.length,
        p.body_yaw_inertia,
        p.total_mass() * GRAVITY * p.friction_radius(),
        p.tail.stop_max,
    ]
    .iter()
    .map(|v| format!("{v:e}"))
    .collect()
}

/// One round of an external code: its JSON, or why there is none.
fn external(program: &str, args: &[String]) -> Result<Value, String> {
    let (cmd, rest) = match program.strip_suffix(".py") {
        Some(_) => (
            std::env::var("RIG_PYTHON").unwrap_or_else(|_| "python3".into()),
            std::iter::once(program.to_string())
                .chain(args.iter().cloned())
                .collect::<Vec<_>>(),
        ),
        None => (program.to_string(), args.to_vec()),
    };
    let out = Command::new(&cmd)
        .args(&rest)
        .output()
        .map_err(|e| format!("{cmd}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{program}: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("failed")
        ));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("{program}: {e}"))
}

/// A code's timing of one trial, over the rounds.
#[derive(Default)]
struct Series {
    samples: Vec<f64>,
    rtol: Option<f64>,
    result: f64,
    reference: f64,
    label: String,
    missing: Option<String>,
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let rounds = if full { 11 } else { 1 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = load_robot(&root.join("fixtures/robots/taylroach.toml"), None)
        .expect("fixture")
        .params;
    let references: Vec<f64> = TRIALS.iter().map(|&(_, mu)| flick(&p, mu, 1e-12)).collect();
    let rig_rtols: Vec<Option<f64>> = TRIALS
        .iter()
        .zip(&references)
        .map(|(&(_, mu), &r)| {
            loosest(|rtol| (flick(&p, mu, rtol) - r).abs() <= TOLERANCE * r.abs())
        })
        .collect();
    let gsl = std::env::var("RIG_GSL_MODEL")
        .unwrap_or_else(|_| root.join("target/gsl_model").to_string_lossy().into_owned());
    let numba = root
        .join("benches/numba_model.py")
        .to_string_lossy()
        .into_owned();
    let scipy = root
        .join("benches/scipy_model.py")
        .to_string_lossy()
        .into_owned();
    let mut args = parameters(&p);
    args.push(TOLERANCE.to_string());
    args.extend(references.iter().map(|r| format!("{r:.17e}")));
    let batch_fast = 2000usize;
    let load_before = load_average();
    // series[code][trial]
    let codes = ["rig", "GSL", "SciPy odeint + numba", "SciPy solve_ivp"];
    let mut series: Vec<Vec<Series>> = (0..codes.len())
        .map(|_| (0..TRIALS.len()).map(|_| Series::default()).collect())
        .collect();
    for round in 0..rounds {
        for (t, &(_, mu)) in TRIALS.iter().enumerate() {
            let s = &mut series[0][t];
            s.reference = references[t];
            s.label = "Dormand–Prince 5(4), events".into();
            match rig_rtols[t] {
                None => s.missing = Some("no rtol down to 1e-12 met the rule".into()),
                Some(rtol) => {
                    s.rtol = Some(rtol);
                    s.result = flick(&p, mu, rtol);
                    s.samples.push(time_batch(batch_fast, || {
                        std::hint::black_box(flick(std::hint::black_box(&p), mu, rtol));
                    }));
                }
            }
        }
        let mut fast_args = args.clone();
        fast_args.extend([batch_fast.to_string(), "1".into()]);
        let mut slow_args = args.clone();
        slow_args.extend(["10".to_string(), "1".into()]);
        let mut solve_ivp_args = vec![
            root.join("fixtures/robots/taylroach.toml")
                .to_string_lossy()
                .into_owned(),
            TOLERANCE.to_string(),
        ];
        solve_ivp_args.extend(references.iter().map(|r| format!("{r:.17e}")));
        for (code, program, run_args) in [
            (1, gsl.as_str(), &fast_args),
            (2, numba.as_str(), &slow_args),
            (3, scipy.as_str(), &solve_ivp_args),
        ] {
            let answer = external(program, run_args);
            for (t, &(name, _)) in TRIALS.iter().enumerate() {
                let s = &mut series[code][t];
                match &answer {
                    Err(why) => s.missing = Some(why.clone()),
                    Ok(v) => {
                        let trial = if code == 3 {
                            &v[name]
                        } else {
                            &v["trials"][name]
                        };
                        s.reference = trial["reference_deg_s"].as_f64().unwrap_or(f64::NAN);
                        // GSL: the fastest stepper that met the rule.
                        let entry = if code == 1 {
                            ["rkf45", "rkck", "rk8pd"]
                                .iter()
                                .filter_map(|k| {
                                    let e = &trial[*k];
                                    e["median_s"].as_f64().map(|m| (k, e, m))
                                })
                                .min_by(|a, b| a.2.total_cmp(&b.2))
                                .map(|(k, e, _)| {
                                    s.label =
                                        format!("GSL {} {k}", v["gsl"].as_str().unwrap_or("?"));
                                    e.clone()
                                })
                                .unwrap_or(Value::Null)
                        } else {
                            s.label = if code == 2 {
                                format!(
                                    "SciPy {} odeint, numba {}",
                                    v["scipy"].as_str().unwrap_or("?"),
                                    v["numba"].as_str().unwrap_or("?")
                                )
                            } else {
                                format!(
                                    "SciPy {} solve_ivp DOP853",
                                    v["scipy"].as_str().unwrap_or("?")
                                )
                            };
                            trial.clone()
                        };
                        match entry["median_s"].as_f64() {
                            Some(m) => {
                                s.samples.push(m);
                                s.rtol = entry["rtol"].as_f64();
                                s.result = entry["result_deg_s"].as_f64().unwrap_or(f64::NAN);
                            }
                            None => {
                                s.missing = Some(format!(
                                    "no setting met the rule ({})",
                                    entry["error"].as_str().unwrap_or("none timed")
                                ))
                            }
                        }
                    }
                }
            }
        }
        if full {
            eprintln!("model_vs_scipy: round {} of {rounds}", round + 1);
        }
    }
    let load_after = load_average();
    println!(
        "rig's model against the same equations elsewhere, at one accuracy rule: the flick's mean yaw rate within {TOLERANCE:e} of rig at rtol 1e-12"
    );
    println!(
        "{rounds} interleaved round(s); load average (1, 5, 15 min) before: {load_before}; after: {load_after}"
    );
    println!(
        "trial          code                                 reference °/s         rtol     result °/s            min ms     median ms  max ms"
    );
    for (t, &(name, _)) in TRIALS.iter().enumerate() {
        for (c, code) in codes.iter().enumerate() {
            let s = &series[c][t];
            let label = if s.label.is_empty() {
                code.to_string()
            } else {
                s.label.clone()
            };
            if s.samples.is_empty() {
                println!(
                    "{name:<14} {label:<36} {}",
                    s.missing.as_deref().unwrap_or("not run")
                );
                continue;
            }
            let (lo, mid, hi) = spread(s.samples.clone());
            println!(
                "{name:<14} {label:<36} {:<21.13} {:<8.0e} {:<21.13} {:>9.4} {:>9.4} {:>9.4}",
                s.reference,
                s.rtol.unwrap_or(f64::NAN),
                s.result,
                lo * 1e3,
                mid * 1e3,
                hi * 1e3
            );
        }
    }
    // Ratios of medians, the slower trial's for each pair.
    let ratio = |code: usize| -> Option<f64> {
        (0..TRIALS.len())
            .map(|t| {
                let (a, b) = (&series[code][t], &series[0][t]);
                (!a.samples.is_empty() && !b.samples.is_empty())
                    .then(|| spread(a.samples.clone()).1 / spread(b.samples.clone()).1)
            })
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.into_iter().fold(f64::INFINITY, f64::min))
    };
    let show = |r: Option<f64>| r.map_or("0".to_string(), |r| format!("{r:.2}"));
    for (code, target) in [(1, 1.0), (2, 10.0), (3, 50.0)] {
        println!(
            "{} / rig (median time, the less favourable trial): {}x (target {target}x)",
            codes[code],
            show(ratio(code))
        );
    }
    println!(
        "SUMMARY model_vs_gsl={} model_vs_numba={} model_speedup_vs_scipy={}",
        show(ratio(1)),
        show(ratio(2)),
        show(ratio(3))
    );
    if !full {
        println!("(one round: a smoke test; `cargo bench --bench model_vs_scipy` measures)");
    }
}
