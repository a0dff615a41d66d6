//! The lab report of a run: what each protocol measured, the model's
//! predictions beside it, the paper's figures redrawn from this run's data,
//! and every published number set beside this run's with a verdict. Written
//! as `report.md`, a self-contained `report.html`, `figures/*.svg` and
//! `tables/*.csv` in the run directory.

use crate::doc::{Block, csv, html, markdown};
use crate::paper::{Claim, Verdict, claims};
use crate::svg::{Plot, Series, Style};
use crate::{Artifact, ReportError, journal};
use rig_analysis::predict::{ModelFigures, model_figures, open_loop};
use rig_analysis::stats::{describe, holm, rms, student_t};
use rig_campaign::store::write_atomic;
use rig_model::RobotParams;
use serde_json::Value;
use std::path::Path;

/// Tail angle the protocols park the tail at before a flick (their default).
const RESET_DEG: f64 = 125.0;

/// Trials of one kind, grouped by condition in order of first appearance.
struct Groups {
    keys: Vec<f64>,
    values: Vec<Vec<f64>>,
}

impl Groups {
    fn of(events: &[Value], kind: &str, key: &str) -> Groups {
        let mut g = Groups {
            keys: Vec::new(),
            values: Vec::new(),
        };
        for e in events
            .iter()
            .filter(|e| e["event"] == "trial_done" && e["kind"] == kind)
        {
            let k = e[key].as_f64().unwrap_or(0.0);
            let v = e["result"].as_f64().unwrap_or(f64::NAN);
            match g.keys.iter().position(|x| *x == k) {
                Some(i) => g.values[i].push(v),
                None => {
                    g.keys.push(k);
                    g.values.push(vec![v]);
                }
            }
        }
        g
    }

    fn at(&self, key: f64) -> Option<&[f64]> {
        self.keys
            .iter()
            .position(|k| (k - key).abs() < 1e-9)
            .map(|i| self.values[i].as_slice())
    }

    fn mean_at(&self, key: f64) -> Option<f64> {
        self.at(key).map(|v| describe(v).mean)
    }
}

fn f(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "–".into()
    }
}

/// Everything the report draws on.
struct Lab {
    events: Vec<Value>,
    params: Option<RobotParams>,
    open: Groups,
    slope: Groups,
    closed: Groups,
    free_fall: Vec<f64>,
    steps: Vec<(f64, f64)>,
    model: Option<ModelFigures>,
    predictions: Vec<(f64, f64, f64)>,
}

impl Lab {
    fn gather(dir: &Path, events: Vec<Value>) -> Lab {
        let start = events
            .iter()
            .find(|e| e["event"] == "run_started")
            .cloned()
            .unwrap_or_default();
        let mut params = start["station_file"]
            .as_str()
            .and_then(|p| rig_campaign::load_station(Path::new(p)).ok())
            .and_then(|s| s.robot.map(|r| r.robot.params));
        if let (Some(p), Some(curve)) = (params.as_mut(), fitted_motor(dir, &events)) {
            p.motor = curve;
        }
        let open = Groups::of(&events, "open-loop-battery", "leg_hz");
        let slope = Groups::of(&events, "slope-friction", "leg_hz");
        let closed = Groups::of(&events, "closed-loop-battery", "command_deg");
        let free_fall = Groups::of(&events, "free-fall", "trial").values.concat();
        let steps = events
            .iter()
            .filter(|e| e["event"] == "trial_done" && e["kind"] == "tail-step")
            .map(|e| {
                (
                    e["result"].as_f64().unwrap_or(f64::NAN),
                    e["extra"]["steady_state_error_deg"]
                        .as_f64()
                        .unwrap_or(f64::NAN),
                )
            })
            .collect();
        let model = params.as_ref().map(model_figures);
        let predictions = match &params {
            Some(p) => open
                .keys
                .iter()
                .filter_map(|&hz| {
                    let mu = slope.mean_at(hz)?;
                    let measured = open.mean_at(hz)?;
                    let predicted = open_loop(p, mu, RESET_DEG, 0.15);
                    Some((hz, predicted, (predicted - measured) / measured * 100.0))
                })
                .collect(),
            None => Vec::new(),
        };
        Lab {
            events,
            params,
            open,
            slope,
            closed,
            free_fall,
            steps,
            model,
            predictions,
        }
    }

    fn ttest_p(&self, a: f64, b: f64) -> Option<f64> {
        let (x, y) = (self.open.at(a)?, self.open.at(b)?);
        (x.len() > 1 && y.len() > 1).then(|| student_t(x, y).p)
    }

    /// The run's value for a claim's measure, if it measured it.
    fn measure(&self, m: &str) -> Option<f64> {
        let (name, arg) = m.split_once('@').unwrap_or((m, ""));
        let num = arg.parse::<f64>().ok();
        let model = self.model.as_ref();
        match name {
            "open_loop_mean" => self.open.mean_at(num?),
            "closed_loop_rms" => self.closed.at(num?).map(rms),
            "free_fall_mean" => {
                (!self.free_fall.is_empty()).then(|| describe(&self.free_fall).mean)
            }
            "model_free_fall" => model.map(|m| m.free_fall),
            "model_error" => {
                let at = num?;
                self.predictions
                    .iter()
                    .find(|p| (p.0 - at).abs() < 1e-9)
                    .map(|p| p.2)
            }
            "model_error_mean" => {
                let running: Vec<f64> = self
                    .predictions
                    .iter()
                    .filter(|p| p.0 > 0.0)
                    .map(|p| p.2.abs())
                    .collect();
                (!running.is_empty()).then(|| running.iter().sum::<f64>() / running.len() as f64)
            }
            "model_crossover_mu" => model?.crossover.map(|c| c.0),
            "model_crossover_rate" => model?.crossover.map(|c| c.1),
            "model_tail" => {
                let at = num?;
                model?
                    .friction
                    .iter()
                    .find(|p| (p.0 - at).abs() < 1e-9)
                    .map(|p| p.1)
            }
            "model_legs" => {
                let at = num?;
                model?
                    .friction
                    .iter()
                    .find(|p| (p.0 - at).abs() < 1e-9)
                    .map(|p| p.2)
            }
            "model_mass_optimum" => model.map(|m| m.mass_optimum_g),
            "model_mass_fraction" => model.map(|m| m.mass_fraction),
            "model_length_fraction" => model.map(|m| m.length_fraction),
            "model_length_gain" => model.map(|m| m.length_gain),
            "tail_step_settling" => (!self.steps.is_empty())
                .then(|| describe(&self.steps.iter().map(|s| s.0).collect::<Vec<_>>()).mean),
            "tail_step_error" => (!self.steps.is_empty())
                .then(|| describe(&self.steps.iter().map(|s| s.1).collect::<Vec<_>>()).mean),
            "ttest_significant" => {
                let (a, b) = arg.split_once('-')?;
                Some(f64::from(u8::from(
                    self.ttest_p(a.parse().ok()?, b.parse().ok()?)? < 0.05,
                )))
            }
            "ttest_none_among" => {
                let hz: Vec<f64> = arg.split(',').filter_map(|v| v.parse().ok()).collect();
                let mut all = true;
                for (i, a) in hz.iter().enumerate() {
                    for b in &hz[i + 1..] {
                        all &= self.ttest_p(*a, *b)? >= 0.05;
                    }
                }
                Some(f64::from(u8::from(all)))
            }
            _ => None,
        }
    }
}

fn fitted_motor(dir: &Path, events: &[Value]) -> Option<rig_model::MotorCurve> {
    let e = events
        .iter()
        .find(|e| e["event"] == "protocol_done" && e["kind"] == "dyno-sweep")?;
    let protocol = e["protocol"].as_str()?;
    rig_campaign::load_motor(&dir.join(protocol).join("fitted-motor.toml"))
        .ok()
        .map(|m| m.curve)
}

/// The comparison table and its CSV.
fn paper_table(lab: &Lab, claims: &[Claim]) -> (Vec<String>, Vec<Vec<String>>) {
    let head = [
        "claim",
        "source",
        "paper",
        "this run",
        "tolerance",
        "verdict",
    ]
    .map(String::from)
    .to_vec();
    let rows = claims
        .iter()
        .map(|c| {
            let measured = if c.measure == "none" {
                None
            } else {
                lab.measure(&c.measure)
            };
            let verdict = c.judge(measured);
            let unit = if c.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", c.unit)
            };
            let show = |v: f64| {
                if c.unit == "yes" {
                    (if v >= 0.5 { "yes" } else { "no" }).to_string()
                } else {
                    format!("{}{unit}", f(v, if v.abs() < 10.0 { 3 } else { 1 }))
                }
            };
            vec![
                c.what.clone(),
                c.source.clone(),
                if c.unit == "yes" {
                    show(c.value)
                } else {
                    format!("{}{unit}", c.value)
                },
                measured.map_or("–".into(), show),
                if c.unit == "yes" {
                    "exact".into()
                } else {
                    c.tolerance().1
                },
                verdict.name().into(),
            ]
        })
        .collect();
    (head, rows)
}

/// Write the report of the run in `dir`.
pub fn write_report(dir: &Path) -> Result<Vec<Artifact>, ReportError> {
    let events = journal(dir)?;
    let start = events
        .iter()
        .find(|e| e["event"] == "run_started")
        .cloned()
        .unwrap_or_default();
    let lab = Lab::gather(dir, events);
    let mut blocks = vec![
        Block::Heading(
            1,
            format!(
                "Lab report: {}",
                start["campaign"].as_str().unwrap_or("run")
            ),
        ),
        Block::Para(format!(
            "Campaign {}, seed {}, station {}{}; rig {}. Set beside the TAYLRoACH paper (shared reference: taylroach-paper.txt).",
            start["campaign"].as_str().unwrap_or("?"),
            start["seed"],
            start["station"].as_str().unwrap_or("?"),
            if start["virtual_time"] == true {
                " (emulated, virtual time)"
            } else {
                ""
            },
            start["rig_version"].as_str().unwrap_or("?"),
        )),
    ];
    let claims = claims();
    let (head, rows) = paper_table(&lab, &claims);
    let count = |v: Verdict| rows.iter().filter(|r| r[5] == v.name()).count();
    blocks.push(Block::Heading(2, "The paper against this run".into()));
    blocks.push(Block::Para(format!(
        "{} of {} published numbers reproduced, {} not reproduced, {} not measured. Tolerances are ours (the paper gives none); see fixtures/paper.toml.",
        count(Verdict::Reproduced),
        rows.len(),
        count(Verdict::NotReproduced),
        count(Verdict::NotMeasured)
    )));
    blocks.push(Block::Table(head.clone(), rows.clone()));
    let mut tables = vec![("paper-comparison.csv".to_string(), csv(&head, &rows))];
    let mut figures: Vec<(String, String)> = Vec::new();
    let mut figure = |blocks: &mut Vec<Block>, file: &str, plot: Plot, caption: &str| {
        let svg = plot.render();
        figures.push((file.to_string(), svg.clone()));
        blocks.push(Block::Figure(file.into(), svg, caption.into()));
    };

    // Fig. 5: the motor.
    blocks.push(Block::Heading(2, "Tail motor (Fig. 5)".into()));
    let sweep = lab
        .events
        .iter()
        .find(|e| e["event"] == "protocol_done" && e["kind"] == "dyno-sweep")
        .and_then(|e| e["protocol"].as_str().map(String::from));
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
            if let Some(m) = fitted_motor(dir, &lab.events) {
                blocks.push(Block::Para(format!(
                    "Fitted piecewise-linear model: plateau {:.4} mN·m, knee {:.0} rpm, no-load {:.0} rpm ({}/fitted-motor.toml).",
                    m.plateau_torque * 1e3,
                    m.knee_speed * 30.0 / std::f64::consts::PI,
                    m.no_load_speed * 30.0 / std::f64::consts::PI,
                    sweep.as_deref().unwrap_or("")
                )));
            }
            figure(
                &mut blocks,
                "fig05-torque-speed.svg",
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
        None => blocks.push(Block::Para(
            "Not measured: the run has no dyno-sweep.".into(),
        )),
    }

    // Slope friction and Fig. 8.
    blocks.push(Block::Heading(
        2,
        "Friction and tail against legs (eq. 12, Fig. 8)".into(),
    ));
    if lab.slope.keys.is_empty() {
        blocks.push(Block::Para(
            "Friction not measured: the run has no slope-friction protocol.".into(),
        ));
    } else {
        let head: Vec<String> = ["leg frequency (Hz)", "n", "mu = tan γ", "sd", "slope γ (°)"]
            .map(String::from)
            .to_vec();
        let rows: Vec<Vec<String>> = lab
            .slope
            .keys
            .iter()
            .zip(&lab.slope.values)
            .map(|(hz, v)| {
                let d = describe(v);
                vec![
                    f(*hz, 1),
                    d.n.to_string(),
                    f(d.mean, 3),
                    f(d.sd, 3),
                    f(d.mean.atan().to_degrees(), 2),
                ]
            })
            .collect();
        tables.push(("slope-friction.csv".into(), csv(&head, &rows)));
        blocks.push(Block::Table(head, rows));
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
        figure(
            &mut blocks,
            "fig08-friction.svg",
            Plot {
                title: "Yaw rate after 150 ms against friction".into(),
                x_label: "friction coefficient mu".into(),
                y_label: "yaw rate (°/s)".into(),
                series,
            },
            "Fig. 8: the model's tail and the legs' limit over friction, with this run's open-loop means at the friction its slope protocol measured.",
        );
    }

    // Free fall.
    blocks.push(Block::Heading(2, "Free fall (IV-A, Fig. 9)".into()));
    if lab.free_fall.is_empty() {
        blocks.push(Block::Para(
            "Not measured: the run has no free-fall protocol.".into(),
        ));
    } else {
        let d = describe(&lab.free_fall);
        blocks.push(Block::Para(format!(
            "{} trials: mean yaw rate {:.1} °/s (sd {:.1}, 95 % CI ± {:.1}); the model gives {}; the paper measured 447 °/s against its model's 530 °/s.",
            d.n, d.mean, d.sd, d.ci95, lab.model.as_ref().map_or("–".into(), |m| format!("{:.1} °/s", m.free_fall))
        )));
    }

    // Fig. 10 and the t-tests.
    blocks.push(Block::Heading(
        2,
        "Open-loop turns by leg frequency (IV-B, Fig. 10)".into(),
    ));
    if lab.open.keys.is_empty() {
        blocks.push(Block::Para(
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
        let rows: Vec<Vec<String>> = lab
            .open
            .keys
            .iter()
            .zip(&lab.open.values)
            .map(|(hz, v)| {
                let d = describe(v);
                let p = lab.predictions.iter().find(|p| p.0 == *hz);
                vec![
                    f(*hz, 1),
                    d.n.to_string(),
                    f(d.mean, 1),
                    f(d.sd, 1),
                    f(d.se, 1),
                    f(d.ci95, 1),
                    p.map_or("–".into(), |p| f(p.1, 1)),
                    p.map_or("–".into(), |p| f(p.2, 1)),
                ]
            })
            .collect();
        tables.push(("open-loop.csv".into(), csv(&head, &rows)));
        blocks.push(Block::Table(head, rows));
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
        figure(
            &mut blocks,
            "fig10-open-loop.svg",
            Plot {
                title: "Open-loop yaw rate by leg frequency".into(),
                x_label: "leg frequency (Hz)".into(),
                y_label: "mean yaw rate over 150 ms (°/s)".into(),
                series,
            },
            "Fig. 10: mean body yaw rate over the 150 ms flick (squares, ±1 sd) and the model's prediction from the measured friction (circles).",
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
        blocks.push(Block::Para("Student's two-sample t-tests (pooled variance) between leg frequencies: two-sided p-values; * p < 0.05, ** also after Holm's correction for all pairs.".into()));
        tables.push(("ttest.csv".into(), csv(&head, &rows)));
        blocks.push(Block::Table(head, rows));
    }

    // Table I and Fig. 13.
    blocks.push(Block::Heading(
        2,
        "Closed-loop turns (V-B, Table I, Fig. 13)".into(),
    ));
    if lab.closed.keys.is_empty() {
        blocks.push(Block::Para(
            "Not measured: the run has no closed-loop-battery.".into(),
        ));
    } else {
        let trials: Vec<&Value> = lab
            .events
            .iter()
            .filter(|e| e["event"] == "trial_done" && e["kind"] == "closed-loop-battery")
            .collect();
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
        let paper = |c: f64| match c as i64 {
            30 => "3.8",
            60 => "4.5",
            90 => "13.2",
            _ => "–",
        };
        let rows: Vec<Vec<String>> = lab
            .closed
            .keys
            .iter()
            .zip(&lab.closed.values)
            .map(|(c, v)| {
                let d = describe(v);
                let hits = trials
                    .iter()
                    .filter(|e| e["command_deg"].as_f64() == Some(*c) && e["hit_stop"] == true)
                    .count();
                vec![
                    f(*c, 0),
                    d.n.to_string(),
                    f(rms(v), 2),
                    f(d.mean, 2),
                    f(d.sd, 2),
                    hits.to_string(),
                    paper(*c).into(),
                ]
            })
            .collect();
        tables.push(("table1.csv".into(), csv(&head, &rows)));
        blocks.push(Block::Table(head, rows));
        let turned = |hit: bool| -> Vec<(f64, f64, f64)> {
            trials
                .iter()
                .filter(|e| (e["hit_stop"] == true) == hit)
                .filter_map(|e| {
                    Some((
                        e["command_deg"].as_f64()?,
                        e["extra"]["turned_deg"].as_f64()?,
                        0.0,
                    ))
                })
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
        figure(
            &mut blocks,
            "fig13-closed-loop.svg",
            Plot {
                title: "Final body angle against command".into(),
                x_label: "commanded turn (°)".into(),
                y_label: "turn at the end of control (°)".into(),
                series,
            },
            "Fig. 13: each trial's turn at the end of the 0.33 s control window; crosses mark trials whose tail hit its stop.",
        );
    }

    // Tail step.
    blocks.push(Block::Heading(2, "Tail position step (V-A)".into()));
    if lab.steps.is_empty() {
        blocks.push(Block::Para(
            "Not measured: the run has no tail-step protocol.".into(),
        ));
    } else {
        let s = describe(&lab.steps.iter().map(|s| s.0).collect::<Vec<_>>());
        let e = describe(&lab.steps.iter().map(|s| s.1).collect::<Vec<_>>());
        blocks.push(Block::Para(format!("{} steps: 5 % settling time {:.3} s (sd {:.3}), steady-state error {:.2}° (sd {:.2}); the paper: 0.46 s and 2.2°.", s.n, s.mean, s.sd, e.mean, e.sd)));
        let first = lab
            .events
            .iter()
            .find(|e| e["event"] == "trial_done" && e["kind"] == "tail-step")
            .and_then(|e| e["file"].as_str().map(String::from));
        if let Some(text) = first.and_then(|file| std::fs::read_to_string(dir.join(file)).ok()) {
            let mut lines = text.lines();
            let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
            let col = |name: &str| header.iter().position(|h| h.starts_with(name));
            if let (Some(t), Some(a)) = (col("timestamp"), col("tailAngle")) {
                let rows: Vec<Vec<f64>> = lines
                    .map(|l| l.split(',').filter_map(|c| c.parse().ok()).collect())
                    .collect();
                let t0 = rows.first().and_then(|r| r.get(t)).copied().unwrap_or(0.0);
                let points = rows
                    .iter()
                    .filter_map(|r| Some((r.get(t)? - t0, *r.get(a)?, 0.0)))
                    .collect();
                figure(
                    &mut blocks,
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
                    "The tail position loop's response to a 90° step (first trial).",
                );
            }
        }
    }

    // The model's section III numbers.
    if let Some(m) = &lab.model {
        blocks.push(Block::Heading(
            2,
            "The model for this robot (section III)".into(),
        ));
        let motor = if fitted_motor(dir, &lab.events).is_some() {
            "the motor fitted by this run's sweep"
        } else {
            "the robot file's motor"
        };
        blocks.push(Block::Para(format!(
            "With {motor}: free fall {:.1} °/s; tail and legs cross at mu = {} ({} °/s); best end mass {:.2} g ({:.1} % of it at the design); {:.1} % of the best at the design length, {:+.1} % when doubled.",
            m.free_fall,
            m.crossover.map_or("–".into(), |c| f(c.0, 3)),
            m.crossover.map_or("–".into(), |c| f(c.1, 1)),
            m.mass_optimum_g, m.mass_fraction, m.length_fraction, m.length_gain
        )));
    }
    if lab.params.is_none() {
        blocks.push(Block::Para("The robot's description could not be loaded from the run's station file, so there are no model predictions.".into()));
    }

    let mut written = Vec::new();
    let write = |name: &str, text: &str| -> Result<std::path::PathBuf, ReportError> {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).map_err(|e| ReportError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        Ok(path)
    };
    for (file, svg) in &figures {
        write(&format!("figures/{file}"), svg)?;
    }
    for (file, text) in &tables {
        write(&format!("tables/{file}"), text)?;
    }
    let md = write("report.md", &markdown(&blocks))?;
    let page = write("report.html", &html("rig lab report", &blocks))?;
    written.push(Artifact {
        path: md,
        summary: format!(
            "lab report: {} reproduced, {} not reproduced, {} not measured",
            count(Verdict::Reproduced),
            count(Verdict::NotReproduced),
            count(Verdict::NotMeasured)
        ),
    });
    written.push(Artifact {
        path: page,
        summary: format!("the same as one page, {} figures inline", figures.len()),
    });
    Ok(written)
}
