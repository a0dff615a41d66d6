//! The turn-path section of the lab report (V-C, Figs. 14–15): per way of
//! turning, the mean turn time, radius, speeds and heading error with their
//! 95 % intervals (from `analysis`), and a figure of the paths with arrows
//! at the body's heading, their length the speed, one colour per method.
//! `lab` gathers the trials; `evidence` answers the claims' `turn_path`
//! measures from them.

use crate::doc::Block;
use crate::lab::{Lab, Out, f};
use rig_analysis::stats::{describe, mean_interval};
use rig_campaign::record::Journal;
use rig_wire::tracker::{TrackFrame, parse_track};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Largest track file the report reads for its figure, bytes.
const MAX_TRACK_BYTES: u64 = 64 << 20;

/// One turn-path trial as the report needs it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PathTrial {
    pub(crate) method: String,
    /// The leg frequency it ran at, Hz.
    pub(crate) leg_hz: Option<f64>,
    /// The turn time, s (the trial's result).
    pub(crate) turn_time_s: f64,
    pub(crate) extra: BTreeMap<String, f64>,
}

impl PathTrial {
    /// A named number of the trial: `turn_time_s` or one of its extras.
    pub(crate) fn get(&self, field: &str) -> Option<f64> {
        if field == "turn_time_s" {
            return self.turn_time_s.is_finite().then_some(self.turn_time_s);
        }
        self.extra.get(field).copied()
    }
}

/// How much of the straight run before the command the paths figure shows,
/// s.
const SHOWN_BEFORE_COMMAND_S: f64 = 0.5;

/// The turn-path trials of the run, and the first trial's track of each
/// method (aligned, from half a second before its command) at the first leg
/// frequency the run turned at, in the order the methods first appear.
pub(crate) fn gather(
    dir: &Path,
    journal: &Journal,
) -> (Vec<PathTrial>, Vec<(String, Vec<TrackFrame>)>) {
    let mut trials = Vec::new();
    let mut tracks: Vec<(String, Vec<TrackFrame>)> = Vec::new();
    let mut first_hz = None;
    for t in journal.trials_of("turn-path") {
        let Some(method) = t.method.clone() else {
            continue;
        };
        let first_hz = *first_hz.get_or_insert(t.leg_hz);
        if t.leg_hz == first_hz
            && !tracks.iter().any(|(m, _)| *m == method)
            && let Some(file) = &t.track_file
            && let Some(track) = read_track(&dir.join(file))
        {
            // The figure starts on the straight run just before the
            // command: the track's first frames can be the robot standing
            // while its tail was parked, its heading still swinging.
            let from = t
                .extra
                .get("command_s")
                .map_or(f64::NEG_INFINITY, |c| c - SHOWN_BEFORE_COMMAND_S);
            let shown: Vec<TrackFrame> = track.into_iter().filter(|f| f.t >= from).collect();
            tracks.push((method.clone(), shown));
        }
        trials.push(PathTrial {
            method,
            leg_hz: t.leg_hz,
            turn_time_s: t.result.unwrap_or(f64::NAN),
            extra: t.extra.clone(),
        });
    }
    (trials, tracks)
}

fn read_track(path: &Path) -> Option<Vec<TrackFrame>> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() || meta.len() > MAX_TRACK_BYTES {
        return None;
    }
    let text = std::fs::read_to_string(path).ok()?;
    parse_track(&text).ok().map(|t| t.aligned())
}

/// The fields the section's table shows: (field, heading, decimals).
const FIELDS: [(&str, &str, usize); 8] = [
    ("turn_time_s", "turn time (s)", 3),
    ("radius_cm", "radius (cm)", 1),
    ("radius_body_lengths", "radius (body lengths)", 2),
    ("speed_before_m_s", "speed before (m/s)", 3),
    ("speed_during_m_s", "speed during (m/s)", 3),
    ("slowdown_pct", "slowdown (%)", 1),
    ("heading_error_deg", "heading error (°)", 1),
    ("path_length_m", "path length (m)", 3),
];

/// The turn-path section.
pub(crate) fn section(lab: &Lab, out: &mut Out) {
    out.blocks
        .push(Block::Heading(2, "Turning paths (V-C, Figs. 14–15)".into()));
    if lab.paths.is_empty() {
        out.blocks.push(Block::Para(
            "Not measured: the run has no turn-path protocol.".into(),
        ));
        return;
    }
    out.blocks.push(Block::Para(
        "Each way of turning 90° from a straight run, measured on the tracked path: the turn time from 10 % to 90 % of the heading change, the radius of the circle fitted to the path over that stretch, the path speed before (0.2 s before the command), during (the 10–90 % stretch) and the slowdown between them, the heading error at the end. Means with their 95 % intervals (Student's t) over the trials.".into(),
    ));
    // One row per way of turning at each leg frequency, in run order.
    let mut groups: Vec<(&str, Option<f64>)> = Vec::new();
    for t in &lab.paths {
        if !groups.contains(&(t.method.as_str(), t.leg_hz)) {
            groups.push((&t.method, t.leg_hz));
        }
    }
    let several_hz = groups.iter().any(|g| g.1 != groups[0].1);
    let label = |method: &str, hz: Option<f64>| match hz {
        Some(hz) if several_hz => format!("{method} at {} Hz", f(hz, 1)),
        _ => method.to_string(),
    };
    let mut head = vec!["method".to_string(), "n".to_string()];
    head.extend(FIELDS.iter().map(|(_, h, _)| h.to_string()));
    let mut rows = Vec::new();
    let mut data = Vec::new();
    for &(m, hz) in &groups {
        let of: Vec<&PathTrial> = lab
            .paths
            .iter()
            .filter(|t| t.method == m && t.leg_hz == hz)
            .collect();
        let name = label(m, hz);
        let mut row = vec![name.clone(), of.len().to_string()];
        let mut kept = vec![name, of.len().to_string()];
        for (field, _, decimals) in FIELDS {
            let values: Vec<f64> = of.iter().filter_map(|t| t.get(field)).collect();
            match mean_interval(&values) {
                Some(i) => {
                    row.push(format!(
                        "{} [{}, {}]",
                        f(i.value, decimals),
                        f(i.low, decimals),
                        f(i.high, decimals)
                    ));
                    kept.push(format!("{},{},{}", i.value, i.low, i.high));
                }
                None if values.len() == 1 => {
                    row.push(f(values[0], decimals));
                    kept.push(format!("{},,", values[0]));
                }
                None => {
                    row.push("–".into());
                    kept.push(",,".into());
                }
            }
        }
        rows.push(row);
        data.push(kept);
    }
    out.blocks.push(Block::Table(head, rows));
    let mut columns = vec!["method".to_string(), "n".to_string()];
    for (field, _, _) in FIELDS {
        columns.push(field.to_string());
        columns.push(format!("{field}_ci95_low"));
        columns.push(format!("{field}_ci95_high"));
    }
    let csv_rows: Vec<Vec<String>> = data
        .into_iter()
        .map(|r| {
            r.into_iter()
                .flat_map(|cell| cell.split(',').map(String::from).collect::<Vec<_>>())
                .collect()
        })
        .collect();
    out.tables.push((
        "turn-paths.csv".into(),
        crate::doc::csv(&columns, &csv_rows),
    ));
    let mut frequencies: Vec<Option<f64>> = Vec::new();
    for g in &groups {
        if !frequencies.contains(&g.1) {
            frequencies.push(g.1);
        }
    }
    let length = lab.params.map(|p| 2.0 * p.body_half_length);
    let speeds: Vec<String> = frequencies
        .iter()
        .filter_map(|&hz| {
            let speeds: Vec<f64> = lab
                .paths
                .iter()
                .filter(|t| t.leg_hz == hz)
                .filter_map(|t| t.get("speed_before_m_s"))
                .collect();
            (!speeds.is_empty()).then(|| {
                let d = describe(&speeds);
                format!(
                    "{} m/s{}{}",
                    f(d.mean, 3),
                    length.map_or(String::new(), |l| format!(
                        " ({} body lengths per second)",
                        f(d.mean / l, 2)
                    )),
                    hz.map_or(String::new(), |hz| format!(" at {} Hz", f(hz, 1))),
                )
            })
        })
        .collect();
    if !speeds.is_empty() {
        out.blocks.push(Block::Para(format!(
            "Running speed before the turns: {} (the paper: 3.2 body lengths per second in the abstract, {} m/s in Table II).",
            speeds.join("; "),
            lab.paper_value("table2-taylroach-speed"),
        )));
    }
    if !lab.path_tracks.is_empty() {
        let svg = paths_svg(&lab.path_tracks, "Paths of the turns (cm, equal axes)");
        out.figures
            .push(("fig14-turn-paths.svg".into(), svg.clone()));
        out.blocks.push(Block::Figure(
            "fig14-turn-paths.svg".into(),
            svg,
            "Fig. 14: the first trial of each way of turning, from 0.5 s before its command, moved to a common start and heading; arrows every 50 ms at the body's heading, their length the speed over the 50 ms around them (the key arrow is 0.3 m/s).".into(),
        ));
    }
    if let Some((method, track)) = lab
        .path_tracks
        .iter()
        .find(|(m, _)| m == "tail-closed-loop")
    {
        let zoom = around_the_turn(track, 0.25);
        let svg = paths_svg(
            &[(method.clone(), zoom)],
            "The gyro-controlled tail turn, close up (cm, equal axes)",
        );
        out.figures
            .push(("fig15-closed-loop-turn.svg".into(), svg.clone()));
        out.blocks.push(Block::Figure(
            "fig15-closed-loop-turn.svg".into(),
            svg,
            "Fig. 15: the gyro-controlled tail turn of Fig. 14, 0.25 s either side of its fastest turning; arrows as in Fig. 14.".into(),
        ));
    }
}

/// The frames within `half` s of the track's fastest heading change.
fn around_the_turn(track: &[TrackFrame], half: f64) -> Vec<TrackFrame> {
    let fastest = track
        .windows(2)
        .filter_map(|w| {
            let rate = (w[1].heading_deg? - w[0].heading_deg?).abs() / (w[1].t - w[0].t);
            Some((w[0].t, rate))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.0, |(t, _)| t);
    track
        .iter()
        .filter(|f| (f.t - fastest).abs() <= half)
        .copied()
        .collect()
}

const COLOURS: [&str; 3] = ["#1f77b4", "#d62728", "#2ca02c"];

/// A frame as drawn: time (s), x and y (cm) and heading (°) in the path's
/// own start frame.
type Drawn = (f64, f64, f64, f64);

/// The paths, each moved to start at the origin heading along +x, in cm on
/// equal axes, with heading arrows scaled to speed.
pub(crate) fn paths_svg(tracks: &[(String, Vec<TrackFrame>)], title: &str) -> String {
    // Each path in its own start frame: origin at the first frame, rotated
    // by its heading over the first 0.1 s.
    let shaped: Vec<(&str, Vec<Drawn>)> = tracks
        .iter()
        .filter(|(_, frames)| frames.len() >= 3)
        .map(|(method, frames)| {
            let first = frames[0];
            let early: Vec<f64> = frames
                .iter()
                .take_while(|p| p.t - first.t <= 0.1)
                .filter_map(|p| p.heading_deg)
                .collect();
            let h0 = if early.is_empty() {
                0.0
            } else {
                early.iter().sum::<f64>() / early.len() as f64
            };
            let (s, c) = (-h0.to_radians()).sin_cos();
            let points = frames
                .iter()
                .map(|p| {
                    let (dx, dy) = (p.x - first.x, p.y - first.y);
                    (
                        p.t,
                        (c * dx - s * dy) * 100.0,
                        (s * dx + c * dy) * 100.0,
                        p.heading_deg.map_or(f64::NAN, |h| h - h0),
                    )
                })
                .collect();
            (method.as_str(), points)
        })
        .collect();
    let all = shaped.iter().flat_map(|(_, p)| p.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (0.0_f64, 1.0_f64, 0.0_f64, 1.0_f64);
    for p in all {
        x0 = x0.min(p.1);
        x1 = x1.max(p.1);
        y0 = y0.min(p.2);
        y1 = y1.max(p.2);
    }
    let pad = 0.08 * (x1 - x0).max(y1 - y0) + 1.0;
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let (w, legend) = (640.0, 200.0);
    let scale = ((w - 60.0) / (x1 - x0)).min(520.0 / (y1 - y0));
    let h = (y1 - y0) * scale + 60.0;
    let px = |x: f64| 30.0 + (x - x0) * scale;
    let py = |y: f64| h - 30.0 - (y - y0) * scale;
    let mut svg = String::new();
    let _ = write!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h:.0}" viewBox="0 0 {} {h:.0}" font-family="sans-serif" font-size="12">"#,
        w + legend,
        w + legend
    );
    let _ = write!(
        svg,
        r#"<rect x="0" y="0" width="{}" height="{h:.0}" fill="white"/><text x="30" y="18">{}</text>"#,
        w + legend,
        escape(title)
    );
    // Arrows: 0.3 m/s is 8 % of the plot's extent.
    let cm_per_m_s = 0.08 * (x1 - x0).max(y1 - y0) / 0.3;
    // A scale bar: 5 cm, or 1 cm on a close-up.
    let bar = if (x1 - x0).max(y1 - y0) < 15.0 {
        1.0
    } else {
        5.0
    };
    let _ = write!(
        svg,
        r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="2"/><text x="{:.1}" y="{:.1}">{bar} cm</text>"#,
        px(x0 + pad * 0.3),
        h - 12.0,
        px(x0 + pad * 0.3) + bar * scale,
        h - 12.0,
        px(x0 + pad * 0.3) + bar * scale + 6.0,
        h - 8.0
    );
    // The key arrow: 0.3 m/s.
    let key_x = px(x0 + pad * 0.3) + bar * scale + 60.0;
    let _ = write!(
        svg,
        r#"<line x1="{key_x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="1"/><circle cx="{:.1}" cy="{:.1}" r="1.5"/><text x="{:.1}" y="{:.1}">0.3 m/s</text>"#,
        h - 12.0,
        key_x + 0.3 * cm_per_m_s * scale,
        h - 12.0,
        key_x + 0.3 * cm_per_m_s * scale,
        h - 12.0,
        key_x + 0.3 * cm_per_m_s * scale + 6.0,
        h - 8.0
    );
    for (k, (method, points)) in shaped.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let line: Vec<String> = points
            .iter()
            .map(|p| format!("{:.1},{:.1}", px(p.1), py(p.2)))
            .collect();
        let _ = write!(
            svg,
            r#"<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>"#,
            line.join(" ")
        );
        // Arrows every 50 ms: speed over the 50 ms around each (a camera's
        // noise over one frame's few millimetres would shake it).
        let mut next = points[0].0;
        for (i, p) in points.iter().enumerate() {
            if p.0 < next || !p.3.is_finite() {
                continue;
            }
            let a = points[..i].iter().rev().find(|q| p.0 - q.0 >= 0.025);
            let b = points[i..].iter().find(|q| q.0 - p.0 >= 0.025);
            let (Some(a), Some(b)) = (a, b) else {
                continue;
            };
            next = p.0 + 0.05;
            let speed = ((b.1 - a.1).hypot(b.2 - a.2) / 100.0) / (b.0 - a.0);
            let length = speed * cm_per_m_s;
            let (s, c) = p.3.to_radians().sin_cos();
            let (ex, ey) = (p.1 + c * length, p.2 + s * length);
            let _ = write!(
                svg,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-width="1"/><circle cx="{:.1}" cy="{:.1}" r="1.5" fill="{colour}"/>"#,
                px(p.1),
                py(p.2),
                px(ex),
                py(ey),
                px(ex),
                py(ey)
            );
        }
        let _ = write!(
            svg,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{colour}" stroke-width="3"/><text x="{}" y="{}">{}</text>"#,
            w + 10.0,
            40.0 + 20.0 * k as f64,
            w + 40.0,
            40.0 + 20.0 * k as f64,
            w + 46.0,
            44.0 + 20.0 * k as f64,
            escape(method)
        );
    }
    svg.push_str("</svg>");
    svg
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paths_figure_draws_each_method_with_arrows_and_escapes_names() {
        let frames: Vec<TrackFrame> = (0..100)
            .map(|i| TrackFrame {
                t: f64::from(i) * 0.005,
                x: 0.0016 * f64::from(i),
                y: 0.0,
                heading_deg: Some(0.0),
            })
            .collect();
        let svg = paths_svg(
            &[("legs".into(), frames.clone()), ("<b>".into(), frames)],
            "t",
        );
        assert_eq!(svg.matches("<polyline").count(), 2);
        // 0.5 s of path: an arrow every 50 ms, less the ends, and the key's.
        assert!(svg.matches("<circle").count() >= 9, "{svg}");
        assert!(svg.contains("&lt;b&gt;") && !svg.contains("<b>"));
    }
}
