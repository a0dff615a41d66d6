//! Path metrics on synthetic paths with known answers: a circular arc, a
//! straight line, a noisy arc.

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Straight along x at `speed` until `command_t`, then a circular arc of
/// `radius` turning `turn_deg` (left for positive), then straight again
/// until `end_t`, sampled at `fps`.
fn run_turn_run(
    speed: f64,
    radius: f64,
    turn_deg: f64,
    command_t: f64,
    end_t: f64,
    fps: f64,
) -> Vec<Pose> {
    let rate = speed / radius; // rad/s
    let turn = turn_deg.to_radians();
    let turn_time = turn.abs() / rate;
    let side = turn.signum();
    let frames = (end_t * fps).round() as usize;
    (0..=frames)
        .map(|i| {
            let t = i as f64 / fps;
            let (x, y, heading) = if t <= command_t {
                (speed * t, 0.0, 0.0)
            } else if t <= command_t + turn_time {
                let a = rate * (t - command_t);
                let x0 = speed * command_t;
                (
                    x0 + radius * a.sin(),
                    side * radius * (1.0 - a.cos()),
                    side * a,
                )
            } else {
                let x0 = speed * command_t + radius * turn.abs().sin();
                let y0 = side * radius * (1.0 - turn.abs().cos());
                let s = speed * (t - command_t - turn_time);
                (x0 + s * turn.cos(), y0 + s * turn.sin(), turn)
            };
            Pose {
                t,
                x,
                y,
                heading_deg: heading.to_degrees(),
            }
        })
        .collect()
}

#[test]
fn a_circular_arc_gives_its_radius_time_and_speed() {
    // 0.32 m/s, 4 cm radius: 8 rad/s, a 90° turn in π/16 s.
    let poses = run_turn_run(0.32, 0.04, 90.0, 0.5, 1.5, 500.0);
    let m = turn_metrics(&poses, 0.5, 1.5, 90.0, 0.2).unwrap();
    assert!((m.turn_deg - 90.0).abs() < 1e-9, "{m:?}");
    assert!(m.heading_error_deg.abs() < 1e-9);
    // The heading is linear in time over the arc: 10–90 % is 0.8 of it.
    let expected = 0.8 * std::f64::consts::FRAC_PI_2 / 8.0;
    assert!(
        (m.turn_time_s - expected).abs() < 1e-9,
        "{} vs {expected}",
        m.turn_time_s
    );
    assert!((m.radius_m - 0.04).abs() < 1e-9, "{}", m.radius_m);
    assert!((m.radius_body_lengths(0.1) - 0.4).abs() < 1e-8);
    // Straight runs are measured exactly; on the arc the 20 ms chords
    // under-run it by 1 − sinc(8 rad/s × 10 ms) = 0.107 %.
    assert!(
        (m.speed_before - 0.32).abs() < 1e-9 && (m.speed_after - 0.32).abs() < 1e-9,
        "{m:?}"
    );
    assert!(
        m.speed_during < 0.32 && m.speed_during > 0.32 * (1.0 - 0.0011),
        "{m:?}"
    );
    assert!(m.slowdown_pct().abs() < 0.11);
    assert!(
        (m.path_length_m / (0.32 * 1.5) - 1.0).abs() < 0.0011,
        "{}",
        m.path_length_m
    );
}

#[test]
fn a_right_turn_short_of_its_target_has_a_negative_error() {
    let poses = run_turn_run(0.3, 0.1, -80.0, 0.4, 1.6, 200.0);
    let m = turn_metrics(&poses, 0.4, 1.6, -90.0, 0.2).unwrap();
    assert!((m.turn_deg + 80.0).abs() < 1e-9);
    assert!((m.heading_error_deg + 10.0).abs() < 1e-9, "{m:?}");
    assert!((m.radius_m - 0.1).abs() < 1e-9);
}

#[test]
fn a_straight_line_has_no_radius_and_no_turn() {
    let poses = run_turn_run(0.32, 0.04, 0.0001, 0.5, 1.0, 200.0);
    assert!(matches!(
        turn_metrics(&poses, 0.5, 1.5, 90.0, 0.2),
        Err(PathError::NoTurn(_))
    ));
    let line: Vec<Pose> = (0..50)
        .map(|i| Pose {
            t: i as f64 * 0.01,
            x: 0.3 * i as f64 * 0.01,
            y: 0.1 * i as f64 * 0.01,
            heading_deg: 18.43,
        })
        .collect();
    assert_eq!(fit_circle(&line), None);
    assert!((path_length(&line) - 0.49 * 0.1_f64.hypot(0.3)).abs() < 1e-12);
}

#[test]
fn a_noisy_arc_is_fitted_without_bias() {
    // A camera's noise: 0.3 mm on each coordinate, 0.5° on heading, 200
    // frames/s. Over 200 arcs the mean radius must sit within 3 standard
    // errors of the truth: a biased fit (the bare algebraic one, on short
    // noisy arcs) would be a systematic error, not noise.
    let truth = 0.04;
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let position = Normal::new(0.0, 0.0003).unwrap();
    let heading = Normal::new(0.0, 0.5).unwrap();
    let mut radii = Vec::new();
    let mut times = Vec::new();
    let mut speeds = Vec::new();
    for _ in 0..200 {
        let mut poses = run_turn_run(0.32, truth, 90.0, 0.5, 1.5, 200.0);
        for p in &mut poses {
            p.x += position.sample(&mut rng);
            p.y += position.sample(&mut rng);
            p.heading_deg += heading.sample(&mut rng);
        }
        let m = turn_metrics(&poses, 0.5, 1.5, 90.0, 0.2).unwrap();
        radii.push(m.radius_m);
        times.push(m.turn_time_s);
        speeds.push(m.speed_before);
    }
    let mean_sd = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (mean, sd / n.sqrt())
    };
    let (radius, se) = mean_sd(&radii);
    assert!(
        (radius - truth).abs() < 3.0 * se,
        "mean radius {radius} ± {se} vs {truth}"
    );
    // One window's speed spreads by the end points' noise along the path
    // (√2 × 0.3 mm over 64 mm: 0.66 %); noise across the steps lengthens it
    // by ~0.2 % (path.rs). The mean must show that bias and no more.
    let (speed, se_speed) = mean_sd(&speeds);
    let bias = speed / 0.32 - 1.0;
    assert!(
        bias > -3.0 * se_speed / 0.32 && bias < 0.004,
        "speed bias {bias} (se {se_speed})"
    );
    let (time, se) = mean_sd(&times);
    let expected = 0.8 * std::f64::consts::FRAC_PI_2 / 8.0;
    // The first crossing of a noisy level comes early, by about the noise
    // over the rate (0.5° at 458°/s: ~1 ms); the timing is good to 2 ms.
    assert!(
        (time - expected).abs() < 0.002,
        "{time} ± {se} vs {expected}"
    );
}

#[test]
fn standing_still_after_the_run_is_no_part_of_the_speed_after() {
    let mut poses = run_turn_run(0.32, 0.04, 90.0, 0.5, 1.5, 200.0);
    let last = *poses.last().unwrap();
    // The legs stop at 1.5 s and the recording goes on for 0.5 s.
    poses.extend((1..=100).map(|i| Pose {
        t: last.t + f64::from(i) * 0.005,
        ..last
    }));
    let m = turn_metrics(&poses, 0.5, 1.5, 90.0, 0.2).unwrap();
    assert!((m.speed_after - 0.32).abs() < 1e-9, "{m:?}");
}

#[test]
fn unwrapping_makes_a_heading_continuous() {
    let mut h = vec![170.0, 179.0, -175.0, -160.0, 175.0];
    unwrap_degrees(&mut h);
    assert_eq!(h, vec![170.0, 179.0, 185.0, 200.0, 175.0]);
}

#[test]
fn too_few_poses_or_no_window_is_an_error() {
    let poses = run_turn_run(0.32, 0.04, 90.0, 0.5, 1.5, 100.0);
    assert!(matches!(
        turn_metrics(&poses[..2], 0.5, 1.5, 90.0, 0.2),
        Err(PathError::TooShort(_))
    ));
    assert!(matches!(
        turn_metrics(&poses, -1.0, 1.5, 90.0, 0.2),
        Err(PathError::EmptyWindow(_))
    ));
    let mut back = poses.clone();
    back[10].t = back[9].t;
    assert!(matches!(
        turn_metrics(&back, 0.5, 1.5, 90.0, 0.2),
        Err(PathError::TooShort(_))
    ));
}
