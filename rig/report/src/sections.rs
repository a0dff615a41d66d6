//! The report's sections, one function each: the motor (Fig. 5), friction
//! and Fig. 8, free fall, the open-loop battery with its t-tests (Fig. 10),
//! the closed-loop battery (Table I, Fig. 13), the tail step, and the
//! model's section III numbers. `lab` gathers the data and calls them.

use crate::doc::Block;
use crate::lab::{Lab, Out, f, fitted_motor};
use crate::svg::{Plot, Series, Style};
use crate::tables;
use rig_analysis::stats::{describe, holm, rms};
use std::path::Path;

/// A table's numbers as the page shows them (rounded to `decimals`, "–"
/// where there is none) and as its CSV keeps them (whole, empty where there
/// is none).
fn shown_and_kept(
    numbers: &[Vec<Option<f64>>],
    decimals: &[usize],
) -> (Vec<Vec<String>>, Vec<Vec<String>>) {
    let shown = numbers
        .iter()
        .map(|row| {
            row.iter()
                .zip(decimals)
                .map(|(v, &d)| v.map_or("–".into(), |v| f(v, d)))
                .collect()
        })
        .collect();
    let kept = numbers
        .iter()
        .map(|row| {
            row.iter()
                .map(|v| v.map_or(String::new(), |v| v.to_string()))
                .collect()
        })
        .collect();
    (shown, kept)
}

/// The motor section.
pub(crate) fn motor(lab: &Lab, dir: &Path, out: &mut Out) {
    // Fig. 5: the motor.
    out.blocks
        .push(Block::Heading(2, "Tail motor (Fig. 5)".into()));
    let sweep = lab
        .journal
        .sweeps_done()
        .first()
        .map(|p| p.protocol.clone());
    match sweep
        .as_deref()
        .and_then(|p| std::fs::read_to_string(dir.join(p).join("torque-speed.csv")).ok())
    {
        Some(text) => {
            let rows: Vec<Vec<f64>> = text
                .lines()
                .skip(1)
                .map(|l| l.split(',').filter_map(|c| c.parse().ok()).collect())
                .collect();
            let measured: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| r.len() >= 6)
                .map(|r| (r[1], r[2], r[3]))
                .collect();
            let mut fitted: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| r.len() >= 6)
                .map(|r| (r[1], r[5], 0.0))
                .collect();
            fitted.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let Some(m) = fitted_motor(dir, &lab.journal) {
                out.blocks.push(Block::Para(format!(
                    "Fitted piecewise-linear model: plateau {:.4} mN·m, knee {:.0} rpm, no-load {:.0} rpm ({}/fitted-motor.toml).",
                    m.plateau_torque * 1e3,
                    m.knee_speed * 30.0 / std::f64::consts::PI,
                    m.no_load_speed * 30.0 / std::f64::consts::PI,
                    sweep.as_deref().unwrap_or("")
                )));
            }
            out.figure("fig05-torque-speed.svg",
                Plot {
                    title: "Torque against speed at full effort".into(),
                    x_label: "speed (rpm)".into(),
                    y_label: "torque (mN·m)".into(),
                    series: vec![
                        Series {
                            name: "measured (±1 sd)".into(),
                            style: Style::SquaresWithBars,
                            points: measured,
                        },
                        Series {
                            name: "fitted model".into(),
                            style: Style::Line,
                            points: fitted,
                        },
                    ],
                },
                "Fig. 5: dynamometer readings (mean of each point) and the fitted piecewise-linear model.",
            );
        }
        None => out.blocks.push(Block::Para(
            "Not measured: the run has no dyno-sweep.".into(),
        )),
    }
}

/// The friction section.
pub(crate) fn friction(lab: &Lab, out: &mut Out) {
    // Slope friction and Fig. 8.
    out.blocks.push(Block::Heading(
        2,
        "Friction and tail against legs (eq. 12, Fig. 8)".into(),
    ));
    if lab.slope.keys.is_empty() {
        out.blocks.push(Block::Para(
            "Friction not measured: the run has no slope-friction protocol.".into(),
        ));
    } else {
        let head: Vec<String> = ["leg frequency (Hz)", "n", "mu = tan γ", "sd", "slope γ (°)"]
            .map(String::from)
            .to_vec();
        let numbers: Vec<Vec<Option<f64>>> = lab
            .slope
            .keys
            .iter()
            .zip(&lab.slope.values)
            .map(|(hz, v)| {
                let d = describe(v);
                vec![
                    Some(*hz),
                    Some(d.n as f64),
                    Some(d.mean),
                    Some(d.sd),
                    Some(d.mean.atan().to_degrees()),
                ]
            })
            .collect();
        let (rows, data) = shown_and_kept(&numbers, &[1, 0, 3, 3, 2]);
        out.table("slope-friction.csv", tables::SLOPE_FRICTION, data);
        out.blocks.push(Block::Table(head, rows));
    }
    if let Some(m) = &lab.model {
        let mut series = vec![
            Series {
                name: "tail (model)".into(),
                style: Style::Line,
                points: m.friction.iter().map(|p| (p.0, p.1, 0.0)).collect(),
            },
            Series {
                name: "legs (eq. 13)".into(),
                style: Style::Line,
                points: m.friction.iter().map(|p| (p.0, p.2, 0.0)).collect(),
            },
        ];
        let pairs: Vec<(f64, f64, f64)> = lab
            .open
            .keys
            .iter()
            .filter_map(|&hz| Some((lab.slope.mean_at(hz)?, lab.open.mean_at(hz)?, 0.0)))
            .collect();
        if !pairs.is_empty() {
            series.push(Series {
                name: "this run: open loop at measured mu".into(),
                style: Style::Circles,
                points: pairs,
            });
        }
        out.figure("fig08-friction.svg",
            Plot {
                title: "Yaw rate over the paper's 150 ms flick against friction".into(),
                x_label: "friction coefficient mu".into(),
                y_label: "yaw rate (°/s)".into(),
                series,
            },
            "Fig. 8: the model's tail and the legs' limit over friction, with this run's open-loop means at the friction its slope protocol measured.",
        );
    }
}

/// The free fall section.
pub(crate) fn free_fall(lab: &Lab, out: &mut Out) {
    // Free fall.
    out.blocks
        .push(Block::Heading(2, "Free fall (IV-A, Fig. 9)".into()));
    if lab.free_fall.is_empty() {
        out.blocks.push(Block::Para(
            "Not measured: the run has no free-fall protocol.".into(),
        ));
    } else {
        let d = describe(&lab.free_fall);
        out.blocks.push(Block::Para(format!(
            "{} trials: mean yaw rate {:.1} °/s (sd {:.1}, 95 % CI ± {:.1}); the model gives {}; the paper measured {} °/s against its model's {} °/s.",
            d.n, d.mean, d.sd, d.ci95, lab.model.as_ref().map_or("–".into(), |m| format!("{:.1} °/s", m.free_fall)),
            lab.paper_value("free-fall-measured"), lab.paper_value("free-fall-model")
        )));
        match rig_analysis::lag::battery_lag(&lab.lags) {
            Ok((mid, low, high)) => out.blocks.push(Block::Para(format!(
                "Motor lag: every flick's yaw-rate rise, fitted to the model's free-fall response, dates the torque; the telemetry dates the command only to its sample interval, so each flick bounds the lag, and all {} flicks together put it between {:.2} and {:.2} ms (middle {:.2} ms). The paper assumes {} ms to explain its free-fall gap; the twin's own lag is set from that number (a setting), so this checks the estimate, not the paper.",
                lab.lags.len(), low * 1e3, high * 1e3, mid * 1e3, lab.paper_value("free-fall-lag")
            ))),
            Err(why) if !lab.lags.is_empty() => out.blocks.push(Block::Para(format!(
                "Motor lag: no single lag fits every flick: {why}."
            ))),
            Err(_) => {}
        }
    }
}

/// The open loop section.
pub(crate) fn open_loop(lab: &Lab, out: &mut Out) {
    // Fig. 10 and the t-tests.
    out.blocks.push(Block::Heading(
        2,
        "Open-loop turns by leg frequency (IV-B, Fig. 10)".into(),
    ));
    if lab.open.keys.is_empty() {
        out.blocks.push(Block::Para(
            "Not measured: the run has no open-loop-battery.".into(),
        ));
    } else {
        let head: Vec<String> = [
            "leg frequency (Hz)",
            "n",
            "mean (°/s)",
            "sd",
            "se",
            "95 % CI ±",
            "model (°/s)",
            "model error (%)",
        ]
        .map(String::from)
        .to_vec();
        let numbers: Vec<Vec<Option<f64>>> = lab
            .open
            .keys
            .iter()
            .zip(&lab.open.values)
            .map(|(hz, v)| {
                let d = describe(v);
                let p = lab.predictions.iter().find(|p| p.0 == *hz);
                vec![
                    Some(*hz),
                    Some(d.n as f64),
                    Some(d.mean),
                    Some(d.sd),
                    Some(d.se),
                    Some(d.ci95),
                    p.map(|p| p.1),
                    p.map(|p| p.2),
                ]
            })
            .collect();
        let (rows, data) = shown_and_kept(&numbers, &[1, 0, 1, 1, 1, 1, 1, 1]);
        out.table("open-loop.csv", tables::OPEN_LOOP, data);
        out.blocks.push(Block::Table(head, rows));
        let measured = lab
            .open
            .keys
            .iter()
            .zip(&lab.open.values)
            .map(|(hz, v)| {
                let d = describe(v);
                (*hz, d.mean, d.sd)
            })
            .collect();
        let mut series = vec![Series {
            name: "measured (±1 sd)".into(),
            style: Style::SquaresWithBars,
            points: measured,
        }];
        if !lab.predictions.is_empty() {
            series.push(Series {
                name: "model at measured mu".into(),
                style: Style::Circles,
                points: lab.predictions.iter().map(|p| (p.0, p.1, 0.0)).collect(),
            });
        }
        out.figure("fig10-open-loop.svg",
            Plot {
                title: "Open-loop yaw rate by leg frequency".into(),
                x_label: "leg frequency (Hz)".into(),
                y_label: "mean yaw rate over the flick (°/s)".into(),
                series,
            },
            &format!("Fig. 10: mean body yaw rate over the {} flick (squares, ±1 sd) and the model's prediction from the measured friction (circles).",
                lab.flick.map_or("open-loop".into(), |(_, a)| format!("{:.0} ms", a * 1e3))),
        );
        let hz = &lab.open.keys;
        let mut pairs = Vec::new();
        for i in 0..hz.len() {
            for j in i + 1..hz.len() {
                if let Some(p) = lab.ttest_p(hz[i], hz[j]) {
                    pairs.push((i, j, p));
                }
            }
        }
        let adjusted = holm(&pairs.iter().map(|p| p.2).collect::<Vec<_>>());
        let mut head = vec!["Hz".to_string()];
        head.extend(hz.iter().map(|h| f(*h, 1)));
        let rows: Vec<Vec<String>> = (0..hz.len())
            .map(|i| {
                let mut row = vec![f(hz[i], 1)];
                for j in 0..hz.len() {
                    let cell = pairs
                        .iter()
                        .position(|p| (p.0, p.1) == (i.min(j), i.max(j)))
                        .map_or(String::new(), |k| {
                            let p = pairs[k].2;
                            format!(
                                "{}{}",
                                f(p, 3),
                                if p < 0.05 {
                                    if adjusted[k] < 0.05 { " **" } else { " *" }
                                } else {
                                    ""
                                }
                            )
                        });
                    row.push(cell);
                }
                row
            })
            .collect();
        out.blocks.push(Block::Para("Student's two-sample t-tests (pooled variance) between leg frequencies: two-sided p-values; * p < 0.05, ** also after Holm's correction for all pairs.".into()));
        let data: Vec<Vec<String>> = pairs
            .iter()
            .zip(&adjusted)
            .map(|(&(i, j, p), &holm_p)| {
                vec![
                    hz[i].to_string(),
                    hz[j].to_string(),
                    p.to_string(),
                    holm_p.to_string(),
                    (p < 0.05).to_string(),
                    (holm_p < 0.05).to_string(),
                ]
            })
            .collect();
        out.table("ttest.csv", tables::TTEST, data);
        out.blocks.push(Block::Table(head, rows));
    }
}

/// The closed loop section.
pub(crate) fn closed_loop(lab: &Lab, out: &mut Out) {
    // Table I and Fig. 13.
    out.blocks.push(Block::Heading(
        2,
        "Closed-loop turns (V-B, Table I, Fig. 13)".into(),
    ));
    if lab.closed.keys.is_empty() {
        out.blocks.push(Block::Para(
            "Not measured: the run has no closed-loop-battery.".into(),
        ));
    } else {
        let trials = lab.journal.trials_of("closed-loop-battery");
        let head: Vec<String> = [
            "commanded (°)",
            "n",
            "RMS error (°)",
            "mean error (°)",
            "sd",
            "stop hits",
            "paper RMS (°)",
        ]
        .map(String::from)
        .to_vec();
        let numbers: Vec<Vec<Option<f64>>> = lab
            .closed
            .keys
            .iter()
            .zip(&lab.closed.values)
            .map(|(c, v)| {
                let d = describe(v);
                let hits = trials
                    .iter()
                    .filter(|e| e.command_deg == Some(*c) && e.hit_stop == Some(true))
                    .count();
                let paper = lab
                    .claims
                    .iter()
                    .find(|k| k.id == format!("table1-{c:.0}"))
                    .map(|k| k.value);
                vec![
                    Some(*c),
                    Some(d.n as f64),
                    Some(rms(v)),
                    Some(d.mean),
                    Some(d.sd),
                    Some(hits as f64),
                    paper,
                ]
            })
            .collect();
        let (rows, data) = shown_and_kept(&numbers, &[0, 0, 2, 2, 2, 0, 1]);
        out.table("table1.csv", tables::TABLE1, data);
        out.blocks.push(Block::Table(head, rows));
        let turned = |hit: bool| -> Vec<(f64, f64, f64)> {
            trials
                .iter()
                .filter(|e| (e.hit_stop == Some(true)) == hit)
                .filter_map(|e| Some((e.command_deg?, *e.extra.get("turned_deg")?, 0.0)))
                .collect()
        };
        let top = lab.closed.keys.iter().cloned().fold(0.0, f64::max);
        let series = vec![
            Series {
                name: "commanded".into(),
                style: Style::Line,
                points: vec![(0.0, 0.0, 0.0), (top, top, 0.0)],
            },
            Series {
                name: "final angle".into(),
                style: Style::Circles,
                points: turned(false),
            },
            Series {
                name: "final angle, tail hit its stop".into(),
                style: Style::Crosses,
                points: turned(true),
            },
        ];
        out.figure("fig13-closed-loop.svg",
            Plot {
                title: "Final body angle against command".into(),
                x_label: "commanded turn (°)".into(),
                y_label: "turn at the end of control (°)".into(),
                series,
            },
            &format!("Fig. 13: each trial's turn at the end of the {} control window; crosses mark trials whose tail hit its stop.",
                lab.planned.control_s.map_or("gyro".into(), |c| format!("{c} s"))),
        );
    }
}

/// The tail step section.
pub(crate) fn tail_step(lab: &Lab, dir: &Path, out: &mut Out) {
    // Tail step.
    out.blocks
        .push(Block::Heading(2, "Tail position step (V-A)".into()));
    if lab.steps.is_empty() {
        out.blocks.push(Block::Para(
            "Not measured: the run has no tail-step protocol.".into(),
        ));
    } else {
        let s = describe(&lab.steps.iter().map(|s| s.0).collect::<Vec<_>>());
        let e = describe(&lab.steps.iter().map(|s| s.1).collect::<Vec<_>>());
        out.blocks.push(Block::Para(format!("{} steps: 5 % settling time {:.3} s (sd {:.3}), steady-state error {:.2}° (sd {:.2}); the paper: {} s and {}°.", s.n, s.mean, s.sd, e.mean, e.sd, lab.paper_value("tail-step-settling"), lab.paper_value("tail-step-error"))));
        let first = lab
            .journal
            .trials_of("tail-step")
            .first()
            .and_then(|e| e.file.clone());
        if let Some(text) = first.and_then(|file| std::fs::read_to_string(dir.join(file)).ok()) {
            let mut lines = text.lines();
            let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
            let col = |name: &str| header.iter().position(|h| *h == name);
            if let (Some(t), Some(a)) = (col("timestamp_s"), col("tail_angle_deg")) {
                let rows: Vec<Vec<f64>> = lines
                    .map(|l| l.split(',').filter_map(|c| c.parse().ok()).collect())
                    .collect();
                let t0 = rows.first().and_then(|r| r.get(t)).copied().unwrap_or(0.0);
                let points = rows
                    .iter()
                    .filter_map(|r| Some((r.get(t)? - t0, *r.get(a)?, 0.0)))
                    .collect();
                out.figure(
                    "tail-step.svg",
                    Plot {
                        title: "Tail angle through a step".into(),
                        x_label: "time (s)".into(),
                        y_label: "tail encoder angle (°)".into(),
                        series: vec![Series {
                            name: "first trial".into(),
                            style: Style::Line,
                            points,
                        }],
                    },
                    &format!(
                        "The tail position loop's response to a {} step (first trial).",
                        lab.planned
                            .step_deg
                            .map_or("commanded".into(), |d| format!("{d}°"))
                    ),
                );
            }
        }
    }
}

/// The model section.
pub(crate) fn model(lab: &Lab, dir: &Path, out: &mut Out) {
    // The model's section III numbers.
    if let Some(m) = &lab.model {
        out.blocks.push(Block::Heading(
            2,
            "The model for this robot (section III)".into(),
        ));
        let motor = if fitted_motor(dir, &lab.journal).is_some() {
            "the motor fitted by this run's sweep"
        } else {
            "the robot file's motor"
        };
        out.blocks.push(Block::Para(format!(
            "With {motor}: free fall {:.1} °/s; tail and legs cross at mu = {} ({} °/s); best end mass {:.2} g ({:.1} % of it at the design); {:.1} % of the best at the design length, {:+.1} % when doubled.",
            m.free_fall,
            m.crossover.map_or("–".into(), |c| f(c.0, 3)),
            m.crossover.map_or("–".into(), |c| f(c.1, 1)),
            m.mass_optimum_g, m.mass_fraction, m.length_fraction, m.length_gain
        )));
    }
    if lab.params.is_none() {
        out.blocks.push(Block::Para("The robot's description could not be loaded from the run's station file, so there are no model predictions.".into()));
    }
}
