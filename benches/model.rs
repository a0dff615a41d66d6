//! Benchmark: how fast the tail–body model runs, as simulated seconds per
//! wall second (issues 2 and 18), adaptively (the default: Dormand–Prince
//! with events, rtol 1e-9) and by the fixed 10 µs RK4 step it replaced.
//! Runs with `cargo bench --bench model`; a plain `cargo test --benches`
//! runs it once as a smoke test.
//!
//! Two workloads: the paper's 150 ms free-fall flick (full effort, no
//! friction, what `rig model freefall` integrates), and 10 s of stick-slip on
//! the ground with the effort switching every 50 ms (the emulator's kind of
//! load: contact switches, stop impacts), integrated a millisecond at a time
//! as the twin does. Each is repeated and reported as the median with the
//! fastest and slowest run.

use rig_campaign::load_robot;
use rig_model::dynamics::DEFAULT_STEP;
use rig_model::studies::{Flick, tail_flick};
use rig_model::{Ground, Inputs, Integration, Simulator, State};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

fn measure(repeats: usize, simulated_s: f64, mut run: impl FnMut()) -> (f64, f64, f64) {
    let mut rates: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            run();
            simulated_s / start.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    (rates[rates.len() / 2], rates[0], rates[rates.len() - 1])
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let repeats = if full { 31 } else { 1 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = load_robot(&root.join("fixtures/robots/taylroach.toml"), None)
        .expect("the TAYLRoACH fixture loads");
    let p = robot.params;

    let mut results = Vec::new();
    for (label, integration) in [
        ("adaptive, rtol 1e-9", Integration::default()),
        ("fixed RK4, 10 µs", Integration::Fixed(DEFAULT_STEP)),
    ] {
        let mut flick = Flick::paper(&p);
        flick.integration = integration;
        let free_fall = measure(repeats, flick.duration, || {
            black_box(tail_flick(black_box(&p), &Ground::FREE_FALL, &flick));
        });
        let ground_run_s = 10.0;
        let ground = measure(repeats.min(11), ground_run_s, || {
            let start = State::at_rest(&p, 0.0, p.tail.stop_max);
            let mut sim = Simulator::with_integration(p, start, integration);
            for ms in 0..(ground_run_s * 1e3) as u64 {
                let effort = if (ms / 50).is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                };
                let inputs = Inputs {
                    tail_effort: effort,
                    body_moment: 0.0,
                };
                sim.integrate(1e-3, &inputs, &Ground::coulomb(0.12));
            }
            black_box(sim.state());
        });
        results.push((label, free_fall, ground));
    }
    println!("model speed, simulated seconds per wall second: median (fastest, slowest)");
    println!(
        "integration            150 ms free-fall flick          10 s stick-slip on the ground, 1 ms at a time"
    );
    for (label, (fm, flo, fhi), (gm, glo, ghi)) in &results {
        println!(
            "{label:<22} {fm:>8.0} ({fhi:.0}, {flo:.0}){:>10}{gm:>8.0} ({ghi:.0}, {glo:.0})",
            ""
        );
    }
    println!(
        "SUMMARY model_sim_seconds_per_wall_second={:.0}",
        results[0].1.0
    );
    if !full {
        println!("(one run each: a smoke test; `cargo bench --bench model` measures)");
    }
}
