//! Hand-written SVG line and scatter plots for the report's figures: axes
//! with ticks, lines, points with ±1 sd bars, marked points, a legend. Small
//! and self-contained, so the HTML report needs nothing from the network.

use std::fmt::Write;

const W: f64 = 640.0;
const H: f64 = 400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 55.0;
const COLOURS: [&str; 5] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
/// Width of the legend beside the plot, so it never covers the data.
const LEGEND: f64 = 230.0;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// Squares with ±1 sd bars (the second value of each point).
    SquaresWithBars,
    /// Open circles.
    Circles,
    /// Crosses (the paper's mark for a stop hit).
    Crosses,
}

/// One series: a name for the legend, a style, and `(x, y, spread)` points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Drawing style.
    pub style: Style,
    /// Points: x, y, and the half-length of the bar (0 for none).
    pub points: Vec<(f64, f64, f64)>,
}

/// A plot being described.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Title above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

/// Tick values spanning `[lo, hi]` at a round step.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(raw);
    let first = (lo / step).ceil() * step;
    (0..=20)
        .map(|i| first + f64::from(i) * step)
        .take_while(|v| *v <= hi + step * 1e-9)
        .collect()
}

fn label(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Plot {
    /// The plot as a standalone SVG document.
    pub fn render(&self) -> String {
        let all: Vec<(f64, f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .collect();
        let (mut x0, mut x1) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (mut y0, mut y1) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| {
            (a.min(p.1 - p.2), b.max(p.1 + p.2))
        });
        if all.is_empty() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad_x = ((x1 - x0) * 0.05).max(1e-9);
        let pad_y = ((y1 - y0) * 0.08).max(1e-9);
        (x0, x1) = (x0 - pad_x, x1 + pad_x);
        (y0, y1) = (
            (y0 - pad_y).min(if y0 >= 0.0 { 0.0 } else { y0 - pad_y }),
            y1 + pad_y,
        );
        let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * (W - LEFT - RIGHT);
        let py = |y: f64| H - BOTTOM - (y - y0) / (y1 - y0) * (H - TOP - BOTTOM);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {} {H}" width="{}" height="{H}" font-family="sans-serif" font-size="12">"#,
            W + LEGEND,
            W + LEGEND
        );
        let _ = writeln!(
            s,
            r#"<rect width="{}" height="{H}" fill="white"/>"#,
            W + LEGEND
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" text-anchor="middle" font-size="14">{}</text>"#,
            W / 2.0,
            escape(&self.title)
        );
        let (bx, by) = (px(x0), py(y0));
        let _ = writeln!(
            s,
            r#"<path d="M{bx:.1},{:.1} V{by:.1} H{:.1}" fill="none" stroke="black"/>"#,
            TOP,
            W - RIGHT
        );
        for t in ticks(x0, x1) {
            let x = px(t);
            let _ = writeln!(
                s,
                r#"<line x1="{x:.1}" y1="{by:.1}" x2="{x:.1}" y2="{:.1}" stroke="black"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                by + 5.0,
                by + 18.0,
                label(t)
            );
        }
        for t in ticks(y0, y1) {
            let y = py(t);
            let _ = writeln!(
                s,
                r##"<line x1="{bx:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                W - RIGHT,
                bx - 6.0,
                y + 4.0,
                label(t)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            (LEFT + W - RIGHT) / 2.0,
            H - 12.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="16" y="{:.1}" text-anchor="middle" transform="rotate(-90 16 {:.1})">{}</text>"#,
            (TOP + H - BOTTOM) / 2.0,
            (TOP + H - BOTTOM) / 2.0,
            escape(&self.y_label)
        );
        for (i, series) in self.series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            match series.style {
                Style::Line => {
                    let d: Vec<String> = series
                        .points
                        .iter()
                        .map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1)))
                        .collect();
                    if !d.is_empty() {
                        let _ = writeln!(
                            s,
                            r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2"/>"#,
                            d.join(" ")
                        );
                    }
                }
                Style::SquaresWithBars => {
                    for p in &series.points {
                        let (x, y) = (px(p.0), py(p.1));
                        if p.2 > 0.0 {
                            let _ = writeln!(
                                s,
                                r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="{c}"/>"#,
                                py(p.1 - p.2),
                                py(p.1 + p.2)
                            );
                        }
                        let _ = writeln!(
                            s,
                            r#"<rect x="{:.1}" y="{:.1}" width="8" height="8" fill="{c}"/>"#,
                            x - 4.0,
                            y - 4.0
                        );
                    }
                }
                Style::Circles => {
                    for p in &series.points {
                        let _ = writeln!(
                            s,
                            r#"<circle cx="{:.1}" cy="{:.1}" r="4.5" fill="none" stroke="{c}" stroke-width="1.5"/>"#,
                            px(p.0),
                            py(p.1)
                        );
                    }
                }
                Style::Crosses => {
                    for p in &series.points {
                        let (x, y) = (px(p.0), py(p.1));
                        let _ = writeln!(
                            s,
                            r#"<path d="M{:.1},{:.1} l10,10 m0,-10 l-10,10" stroke="black" stroke-width="2"/>"#,
                            x - 5.0,
                            y - 5.0
                        );
                    }
                }
            }
            let ly = TOP + 6.0 + 16.0 * i as f64;
            let lx = W + 4.0;
            let _ = writeln!(
                s,
                r#"<rect x="{lx:.1}" y="{:.1}" width="10" height="10" fill="{}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
                ly - 9.0,
                if series.style == Style::Crosses {
                    "black"
                } else {
                    c
                },
                lx + 16.0,
                ly,
                escape(&series.name)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.13, 0.61);
        assert_eq!(t.len(), 5);
        for (got, want) in t.iter().zip([0.2, 0.3, 0.4, 0.5, 0.6]) {
            assert!((got - want).abs() < 1e-12, "{t:?}");
        }
    }

    #[test]
    fn renders_a_valid_looking_document() {
        let p = Plot {
            title: "a < b".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                name: "s".into(),
                style: Style::SquaresWithBars,
                points: vec![(0.0, 1.0, 0.5), (1.0, 2.0, 0.0)],
            }],
        };
        let svg = p.render();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("a &lt; b"));
        assert_eq!(
            svg.matches("<rect x=").count(),
            3,
            "two points and a legend swatch"
        );
    }
}
