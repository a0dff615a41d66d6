//! Benchmark: how fast the tail–body model runs at its default step, as
//! simulated seconds per wall second (issue 2). Runs with `cargo bench
//! --bench model`; a plain `cargo test --benches` runs it once as a smoke test.
//!
//! Two workloads: the paper's 150 ms free-fall flick (full effort, no
//! friction, what `rig model freefall` integrates), and 10 s of stick-slip on
//! the ground with the effort switching every 50 ms (the emulator's kind of
//! load: contact switches, stop impacts). Each is repeated and reported as
//! the median with the fastest and slowest run.

use rig_campaign::load_robot;
use rig_model::dynamics::DEFAULT_STEP;
use rig_model::studies::{Flick, tail_flick};
use rig_model::{Ground, Inputs, Simulator, State};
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

    let flick = Flick::paper(&p);
    let free_fall = measure(repeats, flick.duration, || {
        black_box(tail_flick(black_box(&p), &Ground::FREE_FALL, &flick));
    });

    let ground_run_s = 10.0;
    let ground = measure(repeats.min(11), ground_run_s, || {
        let mut sim = Simulator::new(p, State::at_rest(&p, 0.0, p.tail.stop_max), DEFAULT_STEP);
        let switch_every = (0.05 / DEFAULT_STEP) as u64;
        let steps = (ground_run_s / DEFAULT_STEP) as u64;
        for i in 0..steps {
            let effort = if (i / switch_every).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            let inputs = Inputs {
                tail_effort: effort,
                body_moment: 0.0,
            };
            sim.step(&inputs, &Ground::coulomb(0.12));
        }
        black_box(sim.state());
    });

    println!(
        "model speed at the default step of {} µs",
        DEFAULT_STEP * 1e6
    );
    println!("workload                         sim s / wall s: median   fastest   slowest");
    for (name, (median, lo, hi)) in [
        ("150 ms free-fall flick", free_fall),
        ("10 s stick-slip on the ground", ground),
    ] {
        println!("{name:<32} {median:>22.0} {hi:>9.0} {lo:>9.0}");
    }
    println!(
        "SUMMARY model_sim_seconds_per_wall_second={:.0}",
        free_fall.0
    );
    if !full {
        println!("(one run each: a smoke test; `cargo bench --bench model` measures)");
    }
}
