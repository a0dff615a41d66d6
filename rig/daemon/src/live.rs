//! What the web console shows of a running job beyond its state, worked out
//! in the daemon as the runner reports it: each trial's telemetry drawn as
//! SVG figures (by `rig_report::svg`, the report's own plotter) as soon as
//! it is read back, a running table of results per condition with its 95 %
//! interval, and the operator's prompts, which the console answers through
//! [`JobDesk`]. Everything here reaches the page over the job's event
//! stream and `GET /campaigns/{id}/live`.

use crate::jobs::Shared;
use rig_analysis::stats::mean_interval;
use rig_campaign::operator::{Answer, Closed, Desk, Prompt};
use rig_campaign::record::TrialDone;
use rig_report::svg::{Plot, Series, Style};
use rig_wire::{Layout, Sample};
use serde::Serialize;
use serde_json::{Value, json};
use std::sync::mpsc::Sender;
use std::time::{SystemTime, UNIX_EPOCH};
use tokio::sync::broadcast;

/// Telemetry points per series in a console figure: enough to see a flick,
/// small enough for a phone (the run keeps every sample).
const PLOT_POINTS: usize = 400;

/// One condition's results so far.
#[derive(Debug, Clone, Serialize)]
pub struct Condition {
    /// The protocol.
    pub protocol: String,
    /// The condition in words (`90° at 10 Hz`), empty for a protocol with one.
    pub condition: String,
    /// The result's unit.
    pub unit: String,
    /// Every result, in trial order.
    #[serde(skip)]
    pub values: Vec<f64>,
    #[serde(skip)]
    leg_hz: Option<f64>,
    #[serde(skip)]
    command_deg: Option<f64>,
}

/// Telemetry read back and not yet drawn (its trial's result is not in).
#[derive(Debug, Clone)]
struct Pending {
    protocol: String,
    trial: usize,
    layout: Layout,
    samples: Vec<Sample>,
    read_back_ms: u64,
}

/// A job's live view.
#[derive(Debug, Default)]
pub struct Live {
    /// Results by condition, in the order first seen.
    pub conditions: Vec<Condition>,
    /// The last trial's figures (the `plot` event), so a page opened mid-run
    /// has one at once.
    pub last_plot: Option<Value>,
    pending: Option<Pending>,
}

/// Milliseconds since the Unix epoch, the clock the page's `Date.now()`
/// reads.
pub fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

impl Live {
    /// A trial's telemetry came back: it is drawn when its result is in
    /// (the heading figure needs the commanded turn). `read_back_ms` is when
    /// the daemon learnt of it: at the read-back itself when trials run one
    /// at a time, as with a person at the bench; when an emulated station
    /// runs trials side by side, when the trial's results are committed in
    /// order.
    pub fn telemetry(&mut self, protocol: &str, trial: usize, layout: &Layout, samples: &[Sample]) {
        self.pending = Some(Pending {
            protocol: protocol.to_string(),
            trial,
            layout: layout.clone(),
            samples: samples.to_vec(),
            read_back_ms: unix_ms(),
        });
    }

    /// Drop telemetry that will not be drawn (its job has ended).
    pub fn forget_pending(&mut self) {
        self.pending = None;
    }

    /// A trial's result was journaled: it joins its condition, and its
    /// telemetry, if read back, is drawn. Returns the events to send.
    pub fn trial_done(&mut self, done: &TrialDone) -> Vec<Value> {
        let mut events = Vec::new();
        if let Some(p) = self
            .pending
            .take_if(|p| p.protocol == done.protocol && p.trial == done.trial)
        {
            let plot = json!({
                "event": "plot",
                "protocol": p.protocol,
                "trial": p.trial,
                "kind": done.kind,
                "samples": p.samples.len(),
                "read_back_ms": p.read_back_ms,
                "figures": figures(&p.layout, &p.samples, done),
            });
            self.last_plot = Some(plot.clone());
            events.push(plot);
        }
        if let Some(result) = done.result.filter(|r| r.is_finite()) {
            let at = self.conditions.iter().position(|c| {
                c.protocol == done.protocol
                    && c.leg_hz == done.leg_hz
                    && c.command_deg == done.command_deg
            });
            let at = at.unwrap_or_else(|| {
                self.conditions.push(Condition {
                    protocol: done.protocol.clone(),
                    condition: condition_label(done.command_deg, done.leg_hz),
                    unit: done.unit.clone(),
                    values: Vec::new(),
                    leg_hz: done.leg_hz,
                    command_deg: done.command_deg,
                });
                self.conditions.len() - 1
            });
            self.conditions[at].values.push(result);
            events.push(json!({"event": "results", "rows": self.rows()}));
        }
        events
    }

    /// The results table: per condition its count, mean and the mean's
    /// two-sided 95 % Student interval (none below two results).
    pub fn rows(&self) -> Vec<Value> {
        self.conditions
            .iter()
            .map(|c| {
                let interval = mean_interval(&c.values);
                let mean = c.values.iter().sum::<f64>() / c.values.len().max(1) as f64;
                json!({
                    "protocol": c.protocol,
                    "condition": c.condition,
                    "unit": c.unit,
                    "n": c.values.len(),
                    "mean": mean,
                    "low": interval.as_ref().map(|i| i.low),
                    "high": interval.as_ref().map(|i| i.high),
                })
            })
            .collect()
    }
}

fn condition_label(command_deg: Option<f64>, leg_hz: Option<f64>) -> String {
    match (command_deg, leg_hz) {
        (Some(c), Some(h)) => format!("{c}° at {h} Hz"),
        (Some(c), None) => format!("{c}°"),
        (None, Some(h)) => format!("{h} Hz"),
        (None, None) => String::new(),
    }
}

/// Points of a figure's line: time, value, and no bar.
type Points = Vec<(f64, f64, f64)>;

/// A trial's figures: yaw rate, tail angle, tail command, leg frequency,
/// and for a commanded turn the heading against its target. A series the
/// layout lacks is left out.
fn figures(layout: &Layout, samples: &[Sample], done: &TrialDone) -> Vec<Value> {
    let time = |s: &Sample| s.values[layout.time_field];
    let t0 = samples.first().map_or(0.0, time);
    let every = samples.len().div_ceil(PLOT_POINTS).max(1);
    let series = |field: &str| -> Option<Points> {
        let i = layout.position(field)?;
        Some(
            samples
                .iter()
                .step_by(every)
                .map(|s| (time(s) - t0, s.values[i], 0.0))
                .collect(),
        )
    };
    let title = format!("{} trial {}", done.protocol, done.trial + 1);
    let mut out = Vec::new();
    let mut figure = |name: &str, y_label: &str, lines: Vec<(String, Points)>| {
        if lines.iter().all(|(_, p)| p.is_empty()) {
            return;
        }
        let plot = Plot {
            title: format!("{title}: {name}"),
            x_label: "time since telemetry started (s)".into(),
            y_label: y_label.into(),
            series: lines
                .into_iter()
                .map(|(name, points)| Series {
                    name,
                    style: Style::Line,
                    points,
                })
                .collect(),
        };
        out.push(json!({"name": name, "svg": plot.render()}));
    };
    if let Some(p) = series("gyroZ") {
        figure("yaw rate", "yaw rate (deg/s)", vec![("gyroZ".into(), p)]);
    }
    if let Some(p) = series("tailAngle") {
        figure(
            "tail angle",
            "tail angle (deg)",
            vec![("tailAngle".into(), p)],
        );
    }
    if let Some(p) = series("tailCmd") {
        figure(
            "commanded effort",
            "tail motor command (%)",
            vec![("tailCmd".into(), p)],
        );
    }
    if let Some(p) = leg_frequency(layout, samples, every, t0) {
        figure(
            "leg frequency",
            "leg frequency (Hz)",
            vec![("motorCountL/R over 0.5 s".into(), p)],
        );
    }
    if let (Some(p), Some(target)) = (series("yawAngle"), done.command_deg) {
        let ends = [p.first(), p.last()].map(|q| q.map_or(0.0, |q| q.0));
        let target_line = ends.iter().map(|&t| (t, target, 0.0)).collect();
        figure(
            "heading",
            "heading (deg)",
            vec![
                ("yawAngle".into(), p),
                (format!("target {target}°"), target_line),
            ],
        );
    }
    out
}

/// Leg frequency from the legs' cycle counters (whole cycles): cycles over
/// a 0.5 s window centred on each point, the two sides averaged, so one
/// count is 2 Hz and not a spike.
fn leg_frequency(layout: &Layout, samples: &[Sample], every: usize, t0: f64) -> Option<Points> {
    let sides: Vec<usize> = ["motorCountL", "motorCountR"]
        .iter()
        .filter_map(|f| layout.position(f))
        .collect();
    if sides.is_empty() || samples.len() < 3 {
        return None;
    }
    let time = |s: &Sample| s.values[layout.time_field];
    let half = 0.25;
    let mut out = Vec::new();
    let (mut lo, mut hi) = (0, 0);
    for k in (0..samples.len()).step_by(every) {
        let t = time(&samples[k]);
        while time(&samples[lo]) < t - half {
            lo += 1;
        }
        while hi + 1 < samples.len() && time(&samples[hi + 1]) <= t + half {
            hi += 1;
        }
        let dt = time(&samples[hi]) - time(&samples[lo]);
        if dt <= 0.0 {
            continue;
        }
        let cycles: f64 = sides
            .iter()
            .map(|&i| samples[hi].values[i] - samples[lo].values[i])
            .sum::<f64>()
            / sides.len() as f64;
        out.push((t - t0, cycles / dt, 0.0));
    }
    Some(out)
}

/// An operator prompt waiting in the daemon.
#[derive(Debug)]
pub struct OpenPrompt {
    /// The job that asks.
    pub job: String,
    /// The prompt.
    pub prompt: Prompt,
    /// Where its answer goes.
    pub reply: Sender<Answer>,
}

/// The web console as a desk: a job's prompts go into its state and out on
/// its event stream; `POST /campaigns/{id}/prompt` answers them.
pub struct JobDesk {
    /// The daemon's state.
    pub shared: Shared,
    /// The job.
    pub job: String,
    /// Its event stream.
    pub stream: broadcast::Sender<String>,
}

impl std::fmt::Debug for JobDesk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the web console of job {}", self.job)
    }
}

impl Desk for JobDesk {
    fn post(&self, prompt: &Prompt, reply: Sender<Answer>) {
        let mut s = self.shared.lock().expect("daemon lock");
        s.prompts.insert(
            prompt.id,
            OpenPrompt {
                job: self.job.clone(),
                prompt: prompt.clone(),
                reply,
            },
        );
        if let Some(j) = s.jobs.get_mut(&self.job) {
            j.prompt = Some(prompt.clone());
        }
        let _ = self
            .stream
            .send(json!({"event": "prompt", "prompt": prompt}).to_string());
    }

    fn close(&self, prompt: u64, how: &Closed) {
        let mut s = self.shared.lock().expect("daemon lock");
        s.prompts.remove(&prompt);
        if let Some(j) = s.jobs.get_mut(&self.job)
            && j.prompt.as_ref().is_some_and(|p| p.id == prompt)
        {
            j.prompt = None;
        }
        let (how, answer, source) = match how {
            Closed::Answered(a) => ("answered", Some(&a.choice), Some(&a.source)),
            Closed::TimedOut => ("timed out", None, None),
            Closed::Withdrawn => ("withdrawn", None, None),
        };
        let _ = self.stream.send(
            json!({"event": "prompt_closed", "id": prompt, "how": how, "answer": answer, "source": source})
                .to_string(),
        );
    }
}
