//! Design curves of a merged sweep over the tail (the paper's Figs. 6 and
//! 7, asked of the full twin): for a sweep whose axes include
//! `tail.end_mass_g` or `tail.length_cm`, the twin's open-loop flick yaw
//! rate at each value (the mean over seeds of each cell's mean, with its
//! 95 % Student interval over the seeds), normalized to the curve's best
//! mean, beside the model's: the paper's model figure (a free flick from the
//! upper stop, `rig_model::studies`) and the model of the protocol's own
//! flick on the ground at the twin file's running friction
//! (`rig_analysis::predict::open_loop`), each normalized to its own best.
//! The other axis is held at the value nearest the paper's tail (4 g,
//! 10.2 cm). The closed-loop turns of each point (mean heading error, stop
//! hits) are tabled beside. The model gets each cell's own robot file, so
//! twin and model see the same tail (the spar's mass stays as the file has
//! it when the length changes).

use crate::plan::CellRecord;
use rig_analysis::results::{ConditionSummary, load_results, summarize};
use rig_analysis::stats::mean_interval;
use rig_model::Ground;
use rig_model::studies::{Flick, tail_flick};
use rig_report::svg::{Plot, Series, Style};
use std::fmt::Write;
use std::path::{Path, PathBuf};

const DEG: f64 = std::f64::consts::PI / 180.0;
const MASS: &str = "tail.end_mass_g";
const LENGTH: &str = "tail.length_cm";
/// The paper's tail (II-B).
const PAPER: [(&str, f64); 2] = [(MASS, 4.0), (LENGTH, 10.2)];

/// One design point's numbers.
struct Point {
    values: Vec<(String, f64)>,
    /// Each seed's mean free-fall yaw rate, °/s.
    twin_free: Vec<f64>,
    /// Each seed's mean open-loop yaw rate, °/s.
    twin_open: Vec<f64>,
    /// Each seed's closed-loop summary (mean heading error, stop hits, n).
    turns: Vec<(f64, usize, usize)>,
    model_free: f64,
    model_ground: f64,
}

/// Write `design.md`, `design.csv` and a figure per tail axis into `out`,
/// when the sweep has a tail axis; the files written.
pub fn write_design(
    cells: &[(&CellRecord, &PathBuf)],
    out: &Path,
) -> Result<Vec<(PathBuf, String)>, String> {
    let keys = cells
        .first()
        .map(|(r, _)| r.keys.clone())
        .unwrap_or_default();
    let axes: Vec<&str> = [MASS, LENGTH]
        .into_iter()
        .filter(|k| keys.iter().any(|x| x == k))
        .collect();
    if axes.is_empty() {
        return Ok(Vec::new());
    }
    // Per design point, in the sweep's order.
    let mut points: Vec<(usize, Point)> = Vec::new();
    for (record, run) in cells {
        let summary = summarize(&load_results(&run.join("results.csv"))?);
        let open = pick(&summary, "open-loop-battery");
        let free = pick(&summary, "free-fall");
        let turn = pick(&summary, "closed-loop-battery");
        let at = match points.iter().position(|(p, _)| *p == record.cell.point) {
            Some(i) => i,
            None => {
                let cell_dir = run.parent().ok_or("a run with no cell folder")?;
                let (free, ground) = model(cell_dir)?;
                points.push((
                    record.cell.point,
                    Point {
                        values: record.cell.params.clone(),
                        twin_free: Vec::new(),
                        twin_open: Vec::new(),
                        turns: Vec::new(),
                        model_free: free,
                        model_ground: ground,
                    },
                ));
                points.len() - 1
            }
        };
        if let Some(o) = open {
            points[at].1.twin_open.push(o.mean);
        }
        if let Some(f) = free {
            points[at].1.twin_free.push(f.mean);
        }
        if let Some(t) = turn {
            points[at].1.turns.push((t.mean, t.stop_hits, t.n));
        }
    }
    let value = |p: &Point, key: &str| p.values.iter().find(|(k, _)| k == key).map(|(_, v)| *v);
    let mut md = String::new();
    let _ = writeln!(md, "# Tail design from the twin (Figs. 6-7)\n");
    let _ = writeln!(
        md,
        "Each point: the twin's free fall and its open-loop flick at 10 Hz (the mean over the seeds of each run's mean yaw rate, with the 95 % Student interval over the seeds), each normalized to its curve's best mean, beside the model's free flick from the upper stop (the paper's Figs. 6-7) and the model of the open-loop protocol's flick (150 ms from encoder 125°) on the ground at the twin file's running friction at 10 Hz, each normalized to its own best. The model is given each cell's robot file, so both see the same tail (its spar's mass as the file has it). The last columns: the 60° closed-loop turns' mean heading error and their stop hits.\n"
    );
    let mut csv = String::from(
        "curve,value,free_deg_s,free_low,free_high,free_norm,free_norm_low,free_norm_high,model_free_norm,open_deg_s,open_low,open_high,open_norm,open_norm_low,open_norm_high,model_ground_norm,turn_error_deg,stop_hits,turns\n",
    );
    let mut files = Vec::new();
    for axis in &axes {
        let other = axes_other(axis);
        // The slice: the other axis at the value nearest the paper's.
        let held = other.and_then(|o| {
            let paper = PAPER.iter().find(|(k, _)| *k == o)?.1;
            points
                .iter()
                .filter_map(|(_, p)| value(p, o))
                .min_by(|a, b| (a - paper).abs().total_cmp(&(b - paper).abs()))
                .map(|v| (o, v))
        });
        let mut slice: Vec<&Point> = points
            .iter()
            .map(|(_, p)| p)
            .filter(|p| held.is_none_or(|(o, v)| value(p, o) == Some(v)))
            .collect();
        slice.sort_by(|a, b| {
            let v = |p: &Point| value(p, axis).unwrap_or(f64::NAN);
            v(a).total_cmp(&v(b))
        });
        let free_means: Vec<_> = slice.iter().map(|p| mean_interval(&p.twin_free)).collect();
        let open_means: Vec<_> = slice.iter().map(|p| mean_interval(&p.twin_open)).collect();
        let best_of = |m: &[Option<rig_analysis::stats::Interval>]| {
            m.iter().flatten().map(|i| i.value).fold(f64::MIN, f64::max)
        };
        let (best_twin_free, best_twin_open) = (best_of(&free_means), best_of(&open_means));
        let best_free = slice.iter().map(|p| p.model_free).fold(f64::MIN, f64::max);
        let best_ground = slice
            .iter()
            .map(|p| p.model_ground)
            .fold(f64::MIN, f64::max);
        let (name, unit) = if *axis == MASS {
            ("end mass", "g")
        } else {
            ("length", "cm")
        };
        let _ = writeln!(
            md,
            "## Tail {name}{}\n",
            held.map_or(String::new(), |(o, v)| format!(" ({o} = {v})"))
        );
        let _ = writeln!(
            md,
            "| {name} ({unit}) | twin free fall °/s (95 %) | normalized | model, free flick | twin open loop °/s (95 %) | normalized | model, flick on the ground | 60° turn error ° | stop hits |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
        let shown = |i: &Option<rig_analysis::stats::Interval>, best: f64, n: usize| match i {
            Some(i) => (
                format!("{:.0} [{:.0}, {:.0}]", i.value, i.low, i.high),
                format!(
                    "{:.3} [{:.3}, {:.3}]",
                    i.value / best,
                    i.low / best,
                    i.high / best
                ),
            ),
            None if n == 0 => ("(not in the campaign)".into(), String::new()),
            None => ("(one seed: no interval)".into(), String::new()),
        };
        let mut series_points: [Vec<(f64, f64, f64)>; 4] = Default::default();
        for ((p, fm), om) in slice.iter().zip(&free_means).zip(&open_means) {
            let v = value(p, axis).unwrap_or(f64::NAN);
            let (turn_error, hits, turns) = p.turns.iter().fold((0.0, 0, 0), |(e, h, n), t| {
                (e + t.0 * t.2 as f64, h + t.1, n + t.2)
            });
            let turn_error = turn_error / turns.max(1) as f64;
            let free = p.model_free / best_free;
            let ground = p.model_ground / best_ground;
            series_points[1].push((v, free, 0.0));
            series_points[3].push((v, ground, 0.0));
            if let Some(i) = fm {
                series_points[0].push((
                    v,
                    i.value / best_twin_free,
                    (i.high - i.value) / best_twin_free,
                ));
            }
            if let Some(i) = om {
                series_points[2].push((
                    v,
                    i.value / best_twin_open,
                    (i.high - i.value) / best_twin_open,
                ));
            }
            let (f_abs, f_norm) = shown(fm, best_twin_free, p.twin_free.len());
            let (o_abs, o_norm) = shown(om, best_twin_open, p.twin_open.len());
            let _ = writeln!(
                md,
                "| {v} | {f_abs} | {f_norm} | {free:.3} | {o_abs} | {o_norm} | {ground:.3} | {turn_error:.2} | {hits} of {turns} |"
            );
            let num = |i: &Option<rig_analysis::stats::Interval>, best: f64| {
                i.as_ref().map_or(",,,,,".to_string(), |i| {
                    format!(
                        "{},{},{},{},{},{}",
                        i.value,
                        i.low,
                        i.high,
                        i.value / best,
                        i.low / best,
                        i.high / best
                    )
                })
            };
            let _ = writeln!(
                csv,
                "{name},{v},{},{free},{},{ground},{turn_error},{hits},{turns}",
                num(fm, best_twin_free),
                num(om, best_twin_open)
            );
        }
        let _ = writeln!(md);
        let [
            twin_free_pts,
            model_free_pts,
            twin_open_pts,
            model_ground_pts,
        ] = series_points;
        let plot = Plot {
            title: format!("Normalized body yaw rate against tail {name} (twin beside model)"),
            x_label: format!("tail {name} ({unit})"),
            y_label: "yaw rate / best of the curve".into(),
            series: vec![
                Series {
                    name: "twin, free fall (95 % over seeds)".into(),
                    style: Style::SquaresWithBars,
                    points: twin_free_pts,
                },
                Series {
                    name: "model, free flick (Figs. 6-7)".into(),
                    style: Style::Line,
                    points: model_free_pts,
                },
                Series {
                    name: "twin, open loop at 10 Hz (95 %)".into(),
                    style: Style::Circles,
                    points: twin_open_pts,
                },
                Series {
                    name: "model, that flick on the ground".into(),
                    style: Style::Line,
                    points: model_ground_pts,
                },
            ],
        };
        let file = out.join(format!("design-{}.svg", name.replace(' ', "-")));
        rig_campaign::store::write_atomic(&file, plot.render().as_bytes())
            .map_err(|e| format!("{}: {e}", file.display()))?;
        files.push((file, format!("tail {name}: the twin beside the model")));
    }
    for (name, text) in [("design.md", md), ("design.csv", csv)] {
        let file = out.join(name);
        rig_campaign::store::write_atomic(&file, text.as_bytes())
            .map_err(|e| format!("{}: {e}", file.display()))?;
        files.push((file, "design curves from the twin beside the model".into()));
    }
    Ok(files)
}

fn axes_other(axis: &str) -> Option<&'static str> {
    match axis {
        MASS => Some(LENGTH),
        LENGTH => Some(MASS),
        _ => None,
    }
}

fn pick<'a>(summary: &'a [ConditionSummary], kind: &str) -> Option<&'a ConditionSummary> {
    summary.iter().find(|s| s.kind == kind)
}

/// The model's yaw rates (°/s) for a cell's robot: a free flick from the
/// upper stop, and the protocol's flick (150 ms from encoder 125°) on the
/// ground at the robot file's running friction at 10 Hz.
fn model(cell_dir: &Path) -> Result<(f64, f64), String> {
    let robot =
        rig_campaign::load_robot(&cell_dir.join("robot.toml"), None).map_err(|e| e.to_string())?;
    let p = &robot.params;
    let free = tail_flick(p, &Ground::FREE_FALL, &Flick::paper(p)).mean_yaw_rate / DEG;
    let g = &robot.twin.ground;
    let mu = g.mu_running + (g.mu_standing - g.mu_running) * (-10.0 / g.decay_hz).exp();
    let ground = rig_analysis::predict::open_loop(p, mu, 125.0, 0.15);
    Ok((free, ground))
}
