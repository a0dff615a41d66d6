//! Tests of the firmware twin as a state machine: replies, telemetry timing,
//! erase, reset, the tail controllers on the physics, and determinism.

use super::*;
use rig_wire::commands::{
    Command, EraseSectors, FlashReadback, PidGains, SetTailGains, SetTailQueue, SoftwareReset,
    StartTelemetry, TailKind, TailSegment, WhoAmI,
};
use std::path::Path;

fn config() -> TwinConfig {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/robots/taylroach.toml");
    let robot = rig_campaign::load_robot(&root, None).expect("fixture loads");
    TwinConfig::new(
        robot.params,
        physics(&robot),
        Layout::builtin("taylroach-v1").unwrap(),
    )
}

/// The fixture's twin physics: `rig-campaign` (a dev-dependency) links its
/// own build of this crate, so its types are copied field by field.
fn physics(robot: &rig_campaign::fixtures::Robot) -> TwinPhysics {
    let p = &robot.twin;
    let g = &p.ground;
    TwinPhysics {
        ground: GroundModel {
            mu_standing: g.mu_standing,
            mu_running: g.mu_running,
            decay_hz: g.decay_hz,
            trial_spread: g.trial_spread,
            slip_per_cycle_m: g.slip_per_cycle_m,
            flexure_stiffness: g.flexure_stiffness,
            flexure_damping: g.flexure_damping,
            gait_moment_noise: g.gait_moment_noise,
        },
        command_lag_s: p.command_lag_s,
        tail_deadzone: p.tail_deadzone,
        gyro_noise_deg_s: p.gyro_noise_deg_s,
        gyro_bias_deg_s: p.gyro_bias_deg_s,
        battery_spread: p.battery_spread,
        held_rate_deg_s: p.held_rate_deg_s,
        leg_lag_s: p.leg_lag_s,
        stride_m: p.stride_m,
    }
}

fn run_ms(twin: &mut RobotTwin, ms: u32) {
    for _ in 0..ms {
        twin.tick();
    }
}

fn tail_segment(kind: TailKind, angle: f32, ms: u32, params: [i16; 3]) -> TailSegment {
    TailSegment {
        angle_deg: angle,
        duration_ms: ms,
        kind,
        params,
    }
}

#[test]
fn who_am_i_and_gains_are_answered() {
    let mut twin = RobotTwin::new(config());
    twin.handle(&WhoAmI.payload());
    let gains = SetTailGains(PidGains {
        kp: 300,
        ki: 10,
        kd: 5,
        kaw: 0,
        kff: 0,
    });
    twin.handle(&gains.payload());
    let replies = twin.take_replies();
    assert_eq!(replies[0].command, WhoAmI::ID);
    assert!(String::from_utf8_lossy(&replies[0].data).contains("TAYLRoACH"));
    assert_eq!(replies[1], gains.payload());
}

#[test]
fn telemetry_is_saved_at_150_hz_and_read_back_in_order() {
    let mut twin = RobotTwin::new(config());
    twin.handle(&StartTelemetry(150).payload());
    run_ms(&mut twin, 999);
    assert_eq!(twin.flash_len(), 150, "150 samples in a second");
    run_ms(&mut twin, 100);
    assert_eq!(twin.flash_len(), 150, "then it stops");
    twin.handle(&FlashReadback(150).payload());
    let layout = Layout::builtin("taylroach-v1").unwrap();
    let packets: Vec<_> = std::iter::from_fn(|| twin.next_readback_packet()).collect();
    assert_eq!(packets.len(), 150);
    let times: Vec<f64> = packets
        .iter()
        .map(|p| {
            layout
                .decode(&p.data)
                .unwrap()
                .get(&layout, "timestamp")
                .unwrap()
        })
        .collect();
    for (i, p) in packets.iter().enumerate() {
        assert_eq!(layout.index_of(&layout.decode(&p.data).unwrap()), i as u32);
    }
    let spacing = (times[149] - times[0]) / 149.0;
    assert!((spacing - 1.0 / 150.0).abs() < 1e-4, "{spacing}");
}

#[test]
fn erase_is_echoed_only_when_done() {
    let mut twin = RobotTwin::new(config());
    twin.handle(&EraseSectors(2000).payload());
    // 2000 x 56 bytes = 2 sectors of 64 KiB at 50 ms each.
    run_ms(&mut twin, 99);
    assert!(twin.take_replies().is_empty());
    run_ms(&mut twin, 1);
    assert_eq!(twin.take_replies(), vec![EraseSectors(2000).payload()]);
}

#[test]
fn a_command_during_an_erase_waits_for_it_to_finish() {
    // Regression: an erase finished in the background and wiped flash in
    // the middle of the recording a telemetry start began at once after it
    // (187 of 450 samples). The firmware erases in its main loop, so the
    // start is handled only after the erase.
    let mut twin = RobotTwin::new(config());
    twin.handle(&EraseSectors(450).payload());
    twin.handle(&StartTelemetry(450).payload());
    run_ms(&mut twin, 49);
    assert_eq!(twin.flash_len(), 0, "still erasing, not yet recording");
    run_ms(&mut twin, 1);
    assert_eq!(twin.take_replies(), vec![EraseSectors(450).payload()]);
    run_ms(&mut twin, 3000);
    assert_eq!(twin.flash_len(), 450, "the whole recording survives");
}

#[test]
fn left_and_right_inputs_read_back_as_sent() {
    // Regression: L = 800, R = 200 read back as 800, 800.
    let mut twin = RobotTwin::new(config());
    twin.handle(
        &rig_wire::commands::SetThrustClosedLoop {
            left: 800,
            left_ms: 500,
            right: 200,
            right_ms: 500,
            telemetry_samples: 30,
        }
        .payload(),
    );
    run_ms(&mut twin, 300);
    let layout = Layout::builtin("taylroach-v1").unwrap();
    twin.handle(&FlashReadback(30).payload());
    let last = twin
        .next_readback_packet()
        .map(|_| ())
        .and_then(|_| std::iter::from_fn(|| twin.next_readback_packet()).last());
    let sample = layout.decode(&last.unwrap().data).unwrap();
    assert_eq!(sample.get(&layout, "inputL"), Some(800.0));
    assert_eq!(sample.get(&layout, "inputR"), Some(200.0));
    let (dc_l, dc_r) = (
        sample.get(&layout, "dcL").unwrap(),
        sample.get(&layout, "dcR").unwrap(),
    );
    assert!(
        dc_l > 3.5 * dc_r,
        "the left motor runs faster: {dc_l} vs {dc_r}"
    );
}

#[test]
fn software_reset_answers_and_clears_the_queues() {
    let mut twin = RobotTwin::new(config());
    twin.handle(
        &SetTailQueue(vec![tail_segment(TailKind::Constant, 90.0, 5000, [0; 3])]).payload(),
    );
    run_ms(&mut twin, 2);
    assert!(!twin.motors_off());
    twin.handle(&SoftwareReset.payload());
    assert_eq!(twin.take_replies()[0].data, b"RESET");
    assert!(twin.motors_off());
}

/// Running at 10 Hz (or held in the air), the tail parked at the right end
/// of its range, then a 60° turn under gyro control queued.
fn flick_and_turn(seed: u64, airborne: bool) -> RobotTwin {
    turn(seed, airborne, 60)
}

fn turn(seed: u64, airborne: bool, degrees: i16) -> RobotTwin {
    let mut c = config();
    c.seed = seed;
    let mut twin = RobotTwin::new(c);
    twin.set_environment(Environment {
        airborne,
        ..Environment::default()
    });
    if !airborne {
        twin.handle(
            &rig_wire::commands::SetThrustClosedLoop {
                left: 1000,
                left_ms: 3000,
                right: 1000,
                right_ms: 3000,
                telemetry_samples: 0,
            }
            .payload(),
        );
    }
    twin.handle(
        &SetTailGains(PidGains {
            kp: 200,
            ki: 0,
            kd: 8,
            kaw: 0,
            kff: 0,
        })
        .payload(),
    );
    twin.handle(
        &SetTailQueue(vec![
            tail_segment(TailKind::Constant, 125.0, 1500, [0; 3]),
            tail_segment(TailKind::GyroControl, 0.0, 330, [degrees, 0, 0]),
        ])
        .payload(),
    );
    run_ms(&mut twin, 1500);
    twin
}

#[test]
fn tail_position_loop_reaches_its_target() {
    let twin = flick_and_turn(3, true);
    assert!(
        (twin.encoder_deg() - 125.0).abs() < 5.0,
        "encoder at {}",
        twin.encoder_deg()
    );
}

#[test]
fn gyro_control_turns_the_running_body_to_the_reference() {
    let mut twin = turn(3, false, 30);
    assert!((twin.leg_frequency() - 10.0).abs() < 0.1);
    let start = twin.yaw_estimate_deg();
    run_ms(&mut twin, 330);
    let turned = twin.yaw_estimate_deg() - start;
    assert!((turned - 30.0).abs() < 8.0, "turned {turned}°");
    assert_eq!(twin.physics().stop_impacts, 0);
    // The firmware's forward-Euler yaw tracks the true yaw closely.
    let true_turn = twin.physics().theta.to_degrees() - start;
    assert!(
        (true_turn - turned).abs() < 2.0,
        "true {true_turn} vs estimated {turned}"
    );
}

#[test]
fn the_worm_holds_the_tail_once_gyro_control_lets_go() {
    // A 90° gyro turn, then nothing queued: with no effort the worm drive
    // holds the tail where it is relative to the body (paper II-B, VI),
    // whatever the body still does.
    let mut twin = turn(3, false, 90);
    run_ms(&mut twin, 330 + 20);
    assert!(!twin.tail.busy(), "gyro control is over");
    let held = twin.encoder_deg();
    let yaw = twin.yaw_estimate_deg();
    run_ms(&mut twin, 200);
    assert_eq!(twin.encoder_deg(), held, "the tail stays put");
    assert_eq!(twin.physics().tail, rig_model::TailContact::Held);
    assert_ne!(twin.yaw_estimate_deg(), yaw, "the body is free to turn");
}

#[test]
fn on_a_slope_it_climbs_below_its_friction_and_slides_above() {
    let outcome = |slope_deg: f64| {
        let mut twin = RobotTwin::new(config());
        twin.set_environment(Environment {
            slope_deg,
            ..Environment::default()
        });
        twin.handle(
            &rig_wire::commands::SetThrustClosedLoop {
                left: 1000,
                left_ms: 2000,
                right: 1000,
                right_ms: 2000,
                telemetry_samples: 0,
            }
            .payload(),
        );
        run_ms(&mut twin, 2000);
        (
            twin.slope_progress(),
            twin.effective_mu(10.0).atan().to_degrees(),
        )
    };
    let (_, limit) = outcome(1.0);
    assert!(
        outcome(limit - 2.0).0 > 0.05,
        "climbs below tan⁻¹ μ = {limit}°"
    );
    assert!(outcome(limit + 2.0).0 < -0.05, "slides above it");
}

#[test]
fn same_seed_same_bytes() {
    let run = |seed| {
        let mut twin = flick_and_turn(seed, false);
        twin.handle(&StartTelemetry(60).payload());
        run_ms(&mut twin, 400);
        twin.handle(&FlashReadback(60).payload());
        std::iter::from_fn(|| twin.next_readback_packet())
            .flat_map(|p| p.data)
            .collect::<Vec<u8>>()
    };
    assert_eq!(run(9), run(9));
    assert_ne!(run(9), run(10), "the seed matters");
}

#[test]
fn a_move_queue_that_starts_with_a_flush_runs_once_when_it_arrives_twice() {
    // The driver puts a flush first, so a copy sent again because its TX
    // status was lost does not double the run.
    use rig_wire::commands::{MoveKind, MoveSegment, SetMoveQueue};
    let segment = |kind, ms| MoveSegment {
        input_left: 1000,
        input_right: 1000,
        duration_ms: ms,
        kind,
        params: [0; 3],
        steering_type: 0,
        steering_rate: 0,
    };
    let packet = SetMoveQueue(vec![
        segment(MoveKind::QueueFlush, 0),
        segment(MoveKind::Constant, 300),
    ])
    .payload();
    let mut twin = RobotTwin::new(config());
    twin.handle(&packet);
    run_ms(&mut twin, 100);
    twin.handle(&packet);
    run_ms(&mut twin, 301);
    assert!(
        twin.motors_off(),
        "one 300 ms run after the last copy, not two"
    );
}

#[test]
fn a_command_during_a_read_back_waits_for_it_and_the_flash_it_reads_stays() {
    // Regression: a telemetry start during a read-back cleared the flash the
    // read-back was still sending from, and the twin panicked.
    let mut twin = RobotTwin::new(config());
    twin.handle(&StartTelemetry(30).payload());
    run_ms(&mut twin, 300);
    twin.handle(&FlashReadback(30).payload());
    let first = twin.next_readback_packet();
    assert!(first.is_some());
    twin.handle(&StartTelemetry(30).payload());
    assert_eq!(twin.flash_len(), 30, "the start waits");
    let rest: Vec<_> = std::iter::from_fn(|| twin.next_readback_packet()).collect();
    assert_eq!(
        rest.len(),
        29,
        "the read-back finishes from the flash it began on"
    );
    run_ms(&mut twin, 1);
    assert_eq!(twin.flash_len(), 1, "then the start: a new recording");
}

#[test]
fn a_running_turn_moves_the_body_on_the_floor_along_its_heading() {
    // 10 Hz for 1.5 s, then a 60° gyro turn: the path and the heading a
    // tracker sees, against what the firmware's gyro integral says.
    let mut twin = turn(4, false, 60);
    twin.keep_pose_log();
    let start = twin.body_pose().heading_deg - twin.yaw_estimate_deg();
    for _ in 0..12 {
        run_ms(&mut twin, 50);
        // The tracker's heading is the gyro's, up to its noise and the
        // bias the at-rest average left.
        let pose = twin.body_pose();
        let gyro = twin.yaw_estimate_deg() + start;
        assert!(
            (pose.heading_deg - gyro).abs() < 2.0,
            "{} vs {gyro}",
            pose.heading_deg
        );
    }
    let poses = twin.take_pose_log();
    assert_eq!(poses.len(), 600);
    let turned = poses[599].heading_deg - poses[0].heading_deg;
    assert!(turned > 30.0, "turned {turned}°");
    // Speed along the path is the stride times the leg frequency (0.32 m/s),
    // whatever the heading: 0.6 s covers 19 cm of path, to within the
    // body's swing about the centre of mass.
    let path: f64 = poses
        .windows(2)
        .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
        .sum();
    assert!((path - 0.192).abs() < 0.02, "path {path} m");
    // It runs where it heads.
    let late = &poses[500..];
    let (a, b) = (late[0], late[late.len() - 1]);
    let course = (b.y - a.y).atan2(b.x - a.x).to_degrees();
    assert!(
        (course - b.heading_deg).abs() < 5.0,
        "running at {course}°, heading {}°",
        b.heading_deg
    );
}

#[test]
fn in_the_air_the_tails_impulse_moves_the_body_but_not_the_centre_of_mass() {
    let mut twin = flick_and_turn(3, true);
    let before = twin.body_pose();
    let centre = twin.position();
    // Full effort the other way: the tail swings through its range.
    twin.handle(
        &SetTailQueue(vec![
            TailSegment::idle(0),
            tail_segment(TailKind::Constant, -130.0, 300, [0; 3]),
        ])
        .payload(),
    );
    run_ms(&mut twin, 300);
    let after = twin.body_pose();
    assert_eq!(twin.position(), centre, "nothing pushes the centre of mass");
    let moved = (after.x - before.x).hypot(after.y - before.y);
    // The body's offset from the centre of mass is m_t/M of the tail's lever
    // (kinematics::positions_and_velocities): swinging the tail by ~250°
    // moves it by millimetres, not zero.
    assert!(moved > 1e-3 && moved < 0.02, "body moved {moved} m");
}

#[test]
fn the_legs_turn_the_body_by_differential_drive_no_faster_than_its_scrub_allows() {
    // V-C's legged turn: 10 Hz with the steering loop on, its heading
    // reference ramped 90° at 360 °/s (faster than the legs can follow),
    // then held. Flat out the steering stops one side and runs the other at
    // the motors' top (15 Hz); the body can then turn no faster than the
    // kinematic rate of that differential drive cut by (a / r)² (rig_model's
    // Ground::legs_yaw_rate), and a loop held at its limit gets close
    // (seen: 84.5 against 89.5 °/s; a capped moment turned it at 30 °/s,
    // bare kinematics would allow 740).
    use rig_wire::commands::{MoveKind, MoveSegment, SetMoveQueue, SetSteeringGains};
    let c = config();
    let (stride, a, r) = (
        c.physics.stride_m,
        c.params.body_half_width,
        c.params.friction_radius(),
    );
    let spread = LEG_TOP_HZ;
    let limit = (spread * stride) * a / (2.0 * r * r);
    let run = |ms, rate: f64| MoveSegment {
        input_left: 1000,
        input_right: 1000,
        duration_ms: ms,
        kind: MoveKind::Constant,
        params: [0; 3],
        steering_type: 1,
        steering_rate: (rate * 14.375).round() as i16,
    };
    let mut twin = RobotTwin::new(c);
    twin.handle(
        &SetSteeringGains {
            gains: PidGains {
                kp: 50,
                ki: 0,
                kd: 8,
                kaw: 0,
                kff: 0,
            },
            mode: 1,
        }
        .payload(),
    );
    twin.handle(&SetMoveQueue(vec![run(1000, 0.0), run(250, 360.0), run(3000, 0.0)]).payload());
    run_ms(&mut twin, 1000);
    let start = twin.physics().theta;
    let mut fastest: f64 = 0.0;
    for _ in 0..3000 {
        twin.tick();
        fastest = fastest.max(twin.physics().theta_dot);
    }
    let turned = (twin.physics().theta - start).to_degrees();
    assert!((turned - 90.0).abs() < 5.0, "turned {turned}°");
    assert!(
        fastest <= limit * 1.02 && fastest >= 0.8 * limit,
        "fastest {:.1} °/s against the limit {:.1} °/s",
        fastest.to_degrees(),
        limit.to_degrees()
    );
    // The mean of the sides, and so the running speed, stays at 10 Hz.
    assert!((twin.leg_frequency() - 10.0).abs() < 0.2);
}
