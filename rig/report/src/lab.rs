//! The lab report of a run: what each protocol measured, the model's
//! predictions beside it, the paper's figures redrawn from this run's data,
//! and every published number set beside this run's with a verdict. Written
//! as `report.md`, a self-contained `report.html`, `figures/*.svg` and
//! `tables/*.csv` in the run directory.

use crate::doc::{Block, html, markdown};
use crate::paper::Claim;
use crate::svg::Plot;
use crate::{Artifact, ReportError};
use rig_analysis::predict::{ModelFigures, model_figures, open_loop};
use rig_analysis::stats::{describe, student_t};
use rig_campaign::plan::ProtocolSpec;
use rig_campaign::protocols::batteries::BatteryKind;
use rig_campaign::record::{Journal, Standing, TrialDone};
use rig_campaign::store::{Durability, write_whole};
use rig_model::RobotParams;
use std::path::Path;

/// One closed-loop trial as the report needs it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Turn {
    pub(crate) command: f64,
    pub(crate) error: f64,
    pub(crate) hit_stop: bool,
    pub(crate) reach_s: Option<f64>,
    pub(crate) half_s: Option<f64>,
    pub(crate) peak_s: Option<f64>,
    /// When it was back inside the deadband after its peak, s.
    pub(crate) done_s: Option<f64>,
}

/// Trials of one kind, grouped by condition in order of first appearance.
pub(crate) struct Groups {
    pub(crate) keys: Vec<f64>,
    pub(crate) values: Vec<Vec<f64>>,
}

impl Groups {
    fn of(journal: &Journal, kind: &str, key: impl Fn(&TrialDone) -> Option<f64>) -> Groups {
        let mut g = Groups {
            keys: Vec::new(),
            values: Vec::new(),
        };
        for e in journal.trials_of(kind) {
            let k = key(e).unwrap_or(0.0);
            let v = e.result.unwrap_or(f64::NAN);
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

impl Lab {
    /// The paper's value of claim `id` as the run's claims print it, or
    /// "–" when they have no such claim.
    pub(crate) fn paper_value(&self, id: &str) -> String {
        self.claims
            .iter()
            .find(|c| c.id == id)
            .map_or("–".into(), |c| format!("{}", c.value))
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
    /// Add a data table to `tables/`, its columns as `columns` define them.
    pub(crate) fn table(
        &mut self,
        file: &str,
        columns: &[crate::tables::Column],
        rows: Vec<Vec<String>>,
    ) {
        let head: Vec<String> = columns.iter().map(|c| c.0.to_string()).collect();
        self.tables
            .push((file.to_string(), crate::doc::csv(&head, &rows)));
    }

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
    pub(crate) journal: Journal,
    pub(crate) claims: Vec<Claim>,
    pub(crate) params: Option<RobotParams>,
    pub(crate) open: Groups,
    pub(crate) slope: Groups,
    pub(crate) closed: Groups,
    pub(crate) free_fall: Vec<f64>,
    pub(crate) steps: Vec<(f64, f64)>,
    pub(crate) model: Option<ModelFigures>,
    pub(crate) predictions: Vec<(f64, f64, f64)>,
    /// The model's prediction at each leg frequency with the friction at
    /// the top and at the bottom of its 95 % interval: `(Hz, low, high)`.
    pub(crate) prediction_bounds: Vec<(f64, f64, f64)>,
    pub(crate) turns: Vec<Turn>,
    /// The open-loop battery's tail reset (°) and actuation (s), from the
    /// run's own campaign.
    pub(crate) flick: Option<(f64, f64)>,
    /// What else the run's campaign planned.
    pub(crate) planned: Planned,
    /// The robot file the run's station names.
    pub(crate) robot_file: Option<std::path::PathBuf>,
    /// What calibrated the robot file, from its `[calibration]` table.
    pub(crate) calibration_note: Option<String>,
    /// Each free-fall flick's bounds on the motor lag, s.
    pub(crate) lags: Vec<(f64, f64)>,
    /// The turn-path trials.
    pub(crate) paths: Vec<crate::paths::PathTrial>,
    /// The first track of each way of turning, for the paths figure.
    pub(crate) path_tracks: Vec<(String, Vec<rig_wire::tracker::TrackFrame>)>,
}

/// What the run's campaign.toml planned that the report quotes.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Planned {
    /// The open-loop battery's tail reset (°) and actuation (s).
    pub(crate) flick: Option<(f64, f64)>,
    /// The closed-loop battery's control window, s.
    pub(crate) control_s: Option<f64>,
    /// The tail step, °.
    pub(crate) step_deg: Option<f64>,
}

fn planned_of_campaign(dir: &Path) -> Planned {
    let path = dir.join("campaign.toml");
    let Some(campaign) = std::fs::read_to_string(&path)
        .ok()
        .and_then(|text| rig_campaign::plan::parse_campaign(&path, &text).ok())
    else {
        return Planned::default();
    };
    let first = |kind: BatteryKind| {
        campaign.protocols.iter().find_map(|p| match &p.spec {
            ProtocolSpec::Battery(b) if b.kind == kind => b.trials.first().cloned(),
            _ => None,
        })
    };
    Planned {
        flick: first(BatteryKind::OpenLoop).and_then(|t| Some((t.reset_tail?.0, t.window_s))),
        control_s: first(BatteryKind::ClosedLoop).map(|t| t.window_s),
        step_deg: first(BatteryKind::TailStep).and_then(|t| t.condition.command_deg),
    }
}

/// A paragraph from a robot file's `[calibration]` table, if it has one;
/// the file is named as `shown`.
fn calibration_note(robot_file: &Path, shown: &Path) -> Option<String> {
    let text = std::fs::read_to_string(robot_file).ok()?;
    let doc: toml::Table = toml::from_str(&text).ok()?;
    let cal = doc.get("calibration")?.as_table()?;
    let strings = |key: &str| -> Vec<String> {
        cal.get(key)
            .and_then(|v| v.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    };
    let fitted: Vec<String> = cal
        .get("fitted")
        .and_then(|f| f.as_table())
        .map(|t| {
            t.iter()
                .map(|(k, v)| {
                    let value = v
                        .get("value")
                        .and_then(|x| x.as_float())
                        .unwrap_or(f64::NAN);
                    let ci = v
                        .get("ci95")
                        .map(|x| x.as_float().map_or(x.to_string(), |c| format!("± {c}")))
                        .unwrap_or_default();
                    format!("{k} = {value} ({ci})")
                })
                .collect()
        })
        .unwrap_or_default();
    let mut note = format!(
        "The robot file ({}) was calibrated by `rig calibrate` on {}: {}. At the fit: {}.",
        shown.display(),
        strings("sources").join("; "),
        fitted.join(", "),
        strings("targets").join("; ")
    );
    let split = strings("split");
    if !split.is_empty() {
        note.push_str(&format!(" Split test: {}.", split.join("; ")));
    }
    Some(note)
}

impl Lab {
    pub(crate) fn gather(dir: &Path, journal: Journal, claims: &[Claim]) -> Lab {
        // The run's own station copy, so the report is the same wherever
        // the run directory is and whatever the clone holds now.
        let robot = rig_campaign::load_station(&dir.join(rig_campaign::record::inputs::STATION))
            .ok()
            .and_then(|s| s.robot.map(|r| r.robot));
        // Named as the run keeps it, so the text is the same wherever the
        // run directory is.
        let robot_file = robot.as_ref().map(|r| {
            r.source
                .strip_prefix(dir)
                .unwrap_or(&r.source)
                .to_path_buf()
        });
        let calibration_note = robot
            .as_ref()
            .zip(robot_file.as_ref())
            .and_then(|(r, shown)| calibration_note(&r.source, shown));
        let mut params = robot.map(|r| r.params);
        if let (Some(p), Some(curve)) = (params.as_mut(), fitted_motor(dir, &journal)) {
            p.motor = curve;
        }
        let open = Groups::of(&journal, "open-loop-battery", |t| t.leg_hz);
        let slope = Groups::of(&journal, "slope-friction", |t| t.leg_hz);
        let closed = Groups::of(&journal, "closed-loop-battery", |t| t.command_deg);
        let free_fall = Groups::of(&journal, "free-fall", |_| Some(0.0))
            .values
            .concat();
        let steps = journal
            .trials_of("tail-step")
            .iter()
            .map(|e| {
                (
                    e.result.unwrap_or(f64::NAN),
                    e.extra
                        .get("steady_state_error_deg")
                        .copied()
                        .unwrap_or(f64::NAN),
                )
            })
            .collect();
        let turns = journal
            .trials_of("closed-loop-battery")
            .iter()
            .map(|e| Turn {
                command: e.command_deg.unwrap_or(f64::NAN),
                error: e.result.unwrap_or(f64::NAN),
                hit_stop: e.hit_stop == Some(true),
                reach_s: e.extra.get("reach_time_s").copied(),
                half_s: e.extra.get("half_time_s").copied(),
                peak_s: e.extra.get("peak_time_s").copied(),
                done_s: e.extra.get("done_time_s").copied(),
            })
            .collect();
        let planned = planned_of_campaign(dir);
        let flick = planned.flick;
        let model = params.as_ref().map(model_figures);
        let predictions = match (&params, flick) {
            (Some(p), Some((reset, actuation))) => open
                .keys
                .iter()
                .filter_map(|&hz| {
                    let mu = slope.mean_at(hz)?;
                    let measured = open.mean_at(hz)?;
                    let predicted = open_loop(p, mu, reset, actuation);
                    Some((hz, predicted, (predicted - measured) / measured * 100.0))
                })
                .collect(),
            _ => Vec::new(),
        };
        let prediction_bounds = match (&params, flick) {
            (Some(p), Some((reset, actuation))) => open
                .keys
                .iter()
                .filter_map(|&hz| {
                    let mu = rig_analysis::stats::mean_interval(slope.at(hz)?)?;
                    // More friction, less yaw: the top of the friction's
                    // interval gives the bottom of the prediction's.
                    Some((
                        hz,
                        open_loop(p, mu.high, reset, actuation),
                        open_loop(p, mu.low.max(0.0), reset, actuation),
                    ))
                })
                .collect(),
            _ => Vec::new(),
        };
        let (paths, path_tracks) = crate::paths::gather(dir, &journal);
        let lags = journal
            .trials_of("free-fall")
            .iter()
            .filter_map(|t| {
                Some((
                    t.extra.get("lag_low_ms")? * 1e-3,
                    t.extra.get("lag_high_ms")? * 1e-3,
                ))
            })
            .collect();
        Lab {
            lags,
            paths,
            path_tracks,
            journal,
            claims: claims.to_vec(),
            params,
            open,
            slope,
            closed,
            free_fall,
            steps,
            model,
            predictions,
            prediction_bounds,
            turns,
            flick,
            planned,
            robot_file,
            calibration_note,
        }
    }

    pub(crate) fn ttest_p(&self, a: f64, b: f64) -> Option<f64> {
        let (x, y) = (self.open.at(a)?, self.open.at(b)?);
        (x.len() > 1 && y.len() > 1).then(|| student_t(x, y).p)
    }
}

pub(crate) fn fitted_motor(dir: &Path, journal: &Journal) -> Option<rig_model::MotorCurve> {
    let protocol = &journal.sweeps_done().first()?.protocol;
    rig_campaign::load_motor(&dir.join(protocol).join("fitted-motor.toml"))
        .ok()
        .map(|m| m.curve)
}

/// The first lines of the report of a run that did not finish: what
/// stopped it and what is missing, so nobody mistakes it for a whole run.
pub(crate) fn standing_notice(journal: &Journal) -> Option<String> {
    let missing = journal.missing();
    let lacking = if missing.is_empty() {
        String::new()
    } else {
        format!(" Missing: {}.", missing.join("; "))
    };
    // No path here: the report reads the same wherever the run is.
    let resume = " The figures below use only the data taken; go on with `rig run --resume` on this run directory.";
    let torn = journal.torn.as_ref().map_or(String::new(), |t| {
        format!(
            " The journal's last line ({}) was cut short by a crash and is set aside.",
            t.line
        )
    });
    match journal.standing() {
        Standing::Finished => (!torn.is_empty()).then(|| torn.trim().to_string()),
        Standing::Failed(error) => Some(format!(
            "**This run FAILED and is incomplete**: {error}.{lacking}{resume}{torn}"
        )),
        Standing::Interrupted(during) => Some(format!(
            "**This run was INTERRUPTED and is incomplete** (during {during}).{lacking}{resume}{torn}"
        )),
        Standing::Incomplete => Some(format!(
            "**This run is INCOMPLETE**: its journal ends without a finish, failure or interruption (the process was killed or crashed, or is still running).{lacking}{resume}{torn}"
        )),
    }
}

/// The campaign's acceptance limits as the run's last process checked them.
fn limits_section(checks: &[rig_campaign::record::LimitChecked], out: &mut Out) {
    if checks.is_empty() {
        return;
    }
    let failed = checks.iter().filter(|c| !c.passed).count();
    out.blocks
        .push(Block::Heading(2, "Acceptance limits".into()));
    out.blocks.push(Block::Para(format!(
        "The campaign states limits on its results: {} checked, {} held, {failed} outside{}. Checked once the last protocol ran, on the same statistics as this report (rig/report/src/limits.rs), and journaled as limit_checked.",
        checks.len(),
        checks.len() - failed,
        if failed > 0 { " (the run exits 1)" } else { "" }
    )));
    let full = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    let data: Vec<Vec<String>> = checks
        .iter()
        .map(|c| {
            vec![
                c.protocol.clone().unwrap_or_default(),
                c.condition.clone(),
                c.limit.clone(),
                full(c.value),
                full(c.interval.map(|i| i[0])),
                full(c.interval.map(|i| i[1])),
                c.unit.clone(),
                c.passed.to_string(),
                c.why.clone().unwrap_or_default(),
                c.message.clone(),
            ]
        })
        .collect();
    out.table("limits.csv", crate::tables::LIMITS, data);
    let head: Vec<String> = [
        "limit on",
        "condition",
        "limit",
        "measured",
        "held",
        "why",
        "reason",
    ]
    .map(String::from)
    .to_vec();
    let rows: Vec<Vec<String>> = checks
        .iter()
        .map(|c| {
            vec![
                c.protocol.clone().unwrap_or_else(|| "claims".into()),
                c.condition.clone(),
                c.limit.clone(),
                crate::limits::measured(c),
                if c.passed { "yes" } else { "no" }.into(),
                c.why.clone().unwrap_or_default(),
                c.message.clone(),
            ]
        })
        .collect();
    out.blocks.push(Block::Table(head, rows));
}

/// Write the report of the run in `dir`, its files with `durability`.
pub fn write_report(
    dir: &Path,
    journal: Journal,
    claims: &[Claim],
    durability: Durability,
) -> Result<Vec<Artifact>, ReportError> {
    let start = journal
        .started()
        .cloned()
        .ok_or_else(|| ReportError::NotARun(dir.to_path_buf()))?;
    let notice = standing_notice(&journal);
    let layout = rig_campaign::load_station(&dir.join(rig_campaign::record::inputs::STATION))
        .ok()
        .and_then(|s| s.robot.map(|r| r.layout));
    let dictionary = crate::tables::dictionary(&journal, layout.as_ref());
    let checks: Vec<rig_campaign::record::LimitChecked> =
        journal.limit_checks().into_iter().cloned().collect();
    let lab = Lab::gather(dir, journal, claims);
    let mut blocks = vec![Block::Heading(1, format!("Lab report: {}", start.campaign))];
    if let Some(n) = &notice {
        blocks.push(Block::Para(n.clone()));
    }
    blocks.push(Block::Para(format!(
        "Campaign {}, seed {}, station {}{}; rig {} (commit {}). Set beside the TAYLRoACH paper (shared reference: taylroach-paper.txt).",
        start.campaign,
        start.seed,
        start.station,
        if start.virtual_time {
            " (emulated, virtual time)"
        } else {
            ""
        },
        start.rig_version,
        start.git_commit,
    )));
    let judged = crate::verdicts::judge(&lab, claims);
    let (verdict_blocks, comparison) = crate::verdicts::blocks(&lab, &judged);
    let (consistent, predicted, unmeasured) = crate::verdicts::headline(&judged);
    blocks.extend(verdict_blocks);
    let mut out = Out {
        blocks,
        figures: Vec::new(),
        tables: vec![("paper-comparison.csv".to_string(), comparison)],
    };
    limits_section(&checks, &mut out);

    crate::sections::motor(&lab, dir, &mut out);
    crate::sections::friction(&lab, &mut out);
    crate::sections::free_fall(&lab, &mut out);
    crate::sections::open_loop(&lab, &mut out);
    crate::sections::closed_loop(&lab, &mut out);
    crate::sections::tail_step(&lab, dir, &mut out);
    // Only runs that turned along a path get the section, so reports of
    // campaigns without one read as before.
    if !lab.paths.is_empty() {
        crate::paths::section(&lab, &mut out);
    }
    crate::sections::model(&lab, dir, &mut out);

    let mut written = Vec::new();
    let write = |name: &str, text: &str| -> Result<std::path::PathBuf, ReportError> {
        let path = dir.join(name);
        write_whole(&path, text.as_bytes(), durability).map_err(|e| ReportError::File {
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
    write("data-dictionary.csv", &dictionary)?;
    let md = write("report.md", &markdown(&blocks))?;
    let page = write("report.html", &html("rig lab report", &blocks))?;
    written.push(Artifact {
        path: md,
        summary: format!(
            "lab report{}: {consistent} of {predicted} held-out predictions consistent, {} inconsistent, {unmeasured} not measured",
            if notice.is_some() { " (RUN INCOMPLETE: see its first lines)" } else { "" },
            predicted - consistent - unmeasured
        ),
    });
    written.push(Artifact {
        path: page,
        summary: format!(
            "the same as one page, {} inline",
            if figures.len() == 1 {
                "1 figure".to_string()
            } else {
                format!("{} figures", figures.len())
            }
        ),
    });
    Ok(written)
}
