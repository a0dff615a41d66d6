//! The lab report of a run: what each protocol measured, the model's
//! predictions beside it, the paper's figures redrawn from this run's data,
//! and every published number set beside this run's with a verdict. Written
//! as `report.md`, a self-contained `report.html`, `figures/*.svg` and
//! `tables/*.csv` in the run directory.

use crate::doc::{Block, csv, html, markdown};
use crate::paper::{Claim, Verdict, claims};
use crate::svg::Plot;
use crate::{Artifact, ReportError, journal};
use rig_analysis::predict::{ModelFigures, model_figures, open_loop};
use rig_analysis::stats::{describe, rms, student_t};
use rig_campaign::store::write_atomic;
use rig_model::RobotParams;
use serde_json::Value;
use std::path::Path;

/// Tail angle the protocols park the tail at before a flick (their default).
const RESET_DEG: f64 = 125.0;

/// Trials of one kind, grouped by condition in order of first appearance.
pub(crate) struct Groups {
    pub(crate) keys: Vec<f64>,
    pub(crate) values: Vec<Vec<f64>>,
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

    pub(crate) fn at(&self, key: f64) -> Option<&[f64]> {
        self.keys
            .iter()
            .position(|k| (k - key).abs() < 1e-9)
            .map(|i| self.values[i].as_slice())
    }

    pub(crate) fn mean_at(&self, key: f64) -> Option<f64> {
        self.at(key).map(|v| describe(v).mean)
    }
}

pub(crate) fn f(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "–".into()
    }
}

/// The report as it is being written: its blocks, figures and tables.
pub(crate) struct Out {
    pub(crate) blocks: Vec<Block>,
    pub(crate) figures: Vec<(String, String)>,
    pub(crate) tables: Vec<(String, String)>,
}

impl Out {
    /// Add a figure, to the page and to `figures/`.
    pub(crate) fn figure(&mut self, file: &str, plot: Plot, caption: &str) {
        let svg = plot.render();
        self.figures.push((file.to_string(), svg.clone()));
        self.blocks
            .push(Block::Figure(file.into(), svg, caption.into()));
    }
}

/// Everything the report draws on.
pub(crate) struct Lab {
    pub(crate) events: Vec<Value>,
    pub(crate) params: Option<RobotParams>,
    pub(crate) open: Groups,
    pub(crate) slope: Groups,
    pub(crate) closed: Groups,
    pub(crate) free_fall: Vec<f64>,
    pub(crate) steps: Vec<(f64, f64)>,
    pub(crate) model: Option<ModelFigures>,
    pub(crate) predictions: Vec<(f64, f64, f64)>,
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

    pub(crate) fn ttest_p(&self, a: f64, b: f64) -> Option<f64> {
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

pub(crate) fn fitted_motor(dir: &Path, events: &[Value]) -> Option<rig_model::MotorCurve> {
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
    let mut out = Out {
        blocks,
        figures: Vec::new(),
        tables: vec![("paper-comparison.csv".to_string(), csv(&head, &rows))],
    };

    crate::sections::motor(&lab, dir, &mut out);
    crate::sections::friction(&lab, &mut out);
    crate::sections::free_fall(&lab, &mut out);
    crate::sections::open_loop(&lab, &mut out);
    crate::sections::closed_loop(&lab, &mut out);
    crate::sections::tail_step(&lab, dir, &mut out);
    crate::sections::model(&lab, dir, &mut out);

    let mut written = Vec::new();
    let write = |name: &str, text: &str| -> Result<std::path::PathBuf, ReportError> {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).map_err(|e| ReportError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        Ok(path)
    };
    let Out {
        blocks,
        figures,
        tables,
    } = out;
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
