//! Jobs: one submitted campaign each, persisted as `<runs>/daemon/jobs/<id>.json`
//! on every change. A job waits until every device its station names is
//! free and no earlier job waits for one of them; then it runs on its own
//! thread, and its progress goes to whoever is watching.

use rig_campaign::operator::{Desk, Terminal};
use rig_campaign::runner::{Observer, RunError, RunOptions};
use rig_campaign::station::{DynoLocation, RobotLocation, Station};
use rig_campaign::store::{utc_iso, write_atomic};
use rig_campaign::{load_campaign, load_run, load_station, run_campaign};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::SystemTime;
use tokio::sync::{broadcast, watch};

/// Where a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum State {
    /// Waiting for its devices.
    Queued,
    /// Running.
    Running,
    /// Ran to the end.
    Finished,
    /// Stopped by an error.
    Failed,
    /// Cancelled on request (the hardware made safe first).
    Cancelled,
}

/// What a running job is doing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Progress {
    /// The protocol.
    pub protocol: String,
    /// Step (trial or point), from 0.
    pub step: usize,
    /// Steps in the protocol.
    pub total: usize,
    /// The step in words.
    pub what: String,
    /// Steps of the whole campaign before this one.
    #[serde(default)]
    pub campaign_step: usize,
    /// Steps in the whole campaign.
    #[serde(default)]
    pub campaign_steps: usize,
    /// Wall-clock seconds since the job started (this process).
    #[serde(default)]
    pub elapsed_s: f64,
    /// Seconds left, estimated from the steps done so far at their mean
    /// pace; none before the first step is done.
    #[serde(default)]
    pub left_s: Option<f64>,
}

/// One protocol of a job's campaign and its steps, for campaign-wide
/// progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedSteps {
    /// The protocol's name.
    pub protocol: String,
    /// Its kind.
    pub kind: String,
    /// Its steps (trials or points).
    pub steps: usize,
}

/// One submitted campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Its id.
    pub id: String,
    /// Submission order.
    pub seq: u64,
    /// Where it is.
    pub state: State,
    /// The campaign file it runs.
    pub campaign_file: PathBuf,
    /// The station file it runs on.
    pub station_file: PathBuf,
    /// The campaign's name.
    pub campaign: String,
    /// Devices it needs (serial ports, or an emulated station's roles).
    pub devices: Vec<String>,
    /// When it was submitted, started, finished (UTC).
    pub submitted_utc: String,
    /// When it started.
    pub started_utc: Option<String>,
    /// When it ended.
    pub finished_utc: Option<String>,
    /// Its run directory, once it has one.
    pub run_dir: Option<PathBuf>,
    /// What it is doing.
    pub progress: Option<Progress>,
    /// How it ended, or why it failed.
    pub message: Option<String>,
    /// For a finished job, `rig run`'s exit status: 0 when every limit
    /// held, 1 when its data fell outside one.
    #[serde(default)]
    pub exit_code: Option<u8>,
    /// SHA-256 of the campaign as submitted: a campaign file edited while
    /// its job waited is refused, not run as edited.
    #[serde(default)]
    pub campaign_sha256: Option<String>,
    /// The campaign's protocols and their steps.
    #[serde(default)]
    pub plan: Vec<PlannedSteps>,
    /// The operator step waiting for an answer, if any (not kept over a
    /// restart: the resumed trial asks again).
    #[serde(default, skip_deserializing)]
    pub prompt: Option<rig_campaign::operator::Prompt>,
}

/// The protocols of `campaign` and their steps.
pub fn plan(campaign: &rig_campaign::Campaign) -> Vec<PlannedSteps> {
    campaign
        .protocols
        .iter()
        .map(|p| PlannedSteps {
            protocol: p.name.clone(),
            kind: p.spec.kind().to_string(),
            steps: p.spec.steps(),
        })
        .collect()
}

/// The devices of `station` that `campaign` uses, which its job holds while
/// it runs (a dyno sweep alone leaves the robot free).
pub fn devices(station: &Station, campaign: &rig_campaign::Campaign) -> Vec<String> {
    let mut out = Vec::new();
    let source = station
        .source
        .canonicalize()
        .unwrap_or_else(|_| station.source.clone());
    let robot = campaign.protocols.iter().any(|p| p.spec.needs_robot());
    let dyno = campaign
        .protocols
        .iter()
        .any(|p| matches!(p.spec, rig_campaign::plan::ProtocolSpec::DynoSweep(_)));
    if let Some(r) = station.robot.as_ref().filter(|_| robot) {
        out.push(match &r.location {
            RobotLocation::Serial(p) => format!("serial:{}", p.port),
            RobotLocation::Emulated { .. } => format!("emulated:{}:robot", source.display()),
        });
    }
    if let Some(d) = station.dynamometer.as_ref().filter(|_| dyno) {
        out.push(match &d.location {
            DynoLocation::Serial(p) => format!("serial:{}", p.port),
            DynoLocation::Emulated { .. } => format!("emulated:{}:dynamometer", source.display()),
        });
    }
    out
}

/// Everything the daemon knows.
pub struct Inner {
    /// Jobs by id.
    pub jobs: BTreeMap<String, Job>,
    busy: HashSet<String>,
    cancels: HashMap<String, watch::Sender<bool>>,
    /// Progress streams by job.
    pub streams: HashMap<String, broadcast::Sender<String>>,
    /// What each job's console page shows beyond its state.
    pub live: HashMap<String, crate::live::Live>,
    /// Operator prompts waiting for an answer, by prompt id.
    pub prompts: HashMap<u64, crate::live::OpenPrompt>,
    /// The runs directory.
    pub runs: PathBuf,
    next: u64,
    shutting_down: bool,
    /// Jobs running now (threads not yet done).
    pub running: usize,
}

/// The daemon's shared state.
pub type Shared = Arc<Mutex<Inner>>;

fn jobs_dir(runs: &Path) -> PathBuf {
    runs.join("daemon").join("jobs")
}

impl Inner {
    /// Load every job under `runs`, as a restart finds them.
    pub fn load(runs: &Path) -> std::io::Result<Inner> {
        std::fs::create_dir_all(jobs_dir(runs))?;
        let mut jobs = BTreeMap::new();
        for entry in std::fs::read_dir(jobs_dir(runs))? {
            let path = entry?.path();
            if path.extension().is_some_and(|e| e == "json")
                && let Ok(text) = std::fs::read_to_string(&path)
                && let Ok(job) = serde_json::from_str::<Job>(&text)
            {
                jobs.insert(job.id.clone(), job);
            }
        }
        let next = jobs.values().map(|j| j.seq + 1).max().unwrap_or(1);
        Ok(Inner {
            jobs,
            busy: HashSet::new(),
            cancels: HashMap::new(),
            streams: HashMap::new(),
            live: HashMap::new(),
            prompts: HashMap::new(),
            runs: runs.to_path_buf(),
            next,
            shutting_down: false,
            running: 0,
        })
    }

    /// Write a job's file.
    pub fn persist(&self, id: &str) {
        if let Some(job) = self.jobs.get(id) {
            let path = jobs_dir(&self.runs).join(format!("{id}.json"));
            let _ = write_atomic(
                &path,
                serde_json::to_string_pretty(job)
                    .unwrap_or_default()
                    .as_bytes(),
            );
        }
    }

    /// The folder the next job's files would go in (nothing is taken).
    pub fn peek_dir(&self) -> PathBuf {
        jobs_dir(&self.runs).join(format!("c{:04}", self.next))
    }

    /// A new job's id and the folder for its files.
    pub fn new_id(&mut self) -> (String, u64, PathBuf) {
        let seq = self.next;
        self.next += 1;
        let id = format!("c{seq:04}");
        let dir = jobs_dir(&self.runs).join(&id);
        (id, seq, dir)
    }

    /// The devices jobs name, each with the running job that holds it.
    pub fn devices(&self) -> Vec<(String, Option<String>)> {
        let mut names: Vec<&String> = self.jobs.values().flat_map(|j| &j.devices).collect();
        names.sort();
        names.dedup();
        names
            .into_iter()
            .map(|d| {
                let holder = self
                    .jobs
                    .values()
                    .find(|j| j.state == State::Running && j.devices.contains(d))
                    .map(|j| j.id.clone());
                (d.clone(), holder.filter(|_| self.busy.contains(d)))
            })
            .collect()
    }

    /// Keep what the console shows live only for the jobs a page is likely
    /// to open: telemetry not yet drawn goes with its job's end, and the
    /// figures and results of all but the latest ended jobs are let go.
    fn forget_live_of_ended(&mut self) {
        const KEEP: usize = 16;
        let mut ended: Vec<(u64, String)> = self
            .jobs
            .values()
            .filter(|j| j.state != State::Queued && j.state != State::Running)
            .map(|j| (j.seq, j.id.clone()))
            .collect();
        ended.sort();
        for (_, id) in ended.iter().rev().skip(KEEP) {
            self.live.remove(id);
        }
        for (id, live) in self.live.iter_mut() {
            if self.jobs.get(id).is_none_or(|j| j.state != State::Running) {
                live.forget_pending();
            }
        }
    }

    /// The job's event stream.
    pub fn stream(&mut self, id: &str) -> broadcast::Sender<String> {
        self.streams
            .entry(id.to_string())
            .or_insert_with(|| broadcast::channel(256).0)
            .clone()
    }

    fn set_state(&mut self, id: &str, state: State, message: Option<String>) {
        if let Some(job) = self.jobs.get_mut(id) {
            job.state = state;
            if message.is_some() {
                job.message = message;
            }
            if matches!(state, State::Finished | State::Failed | State::Cancelled) {
                job.finished_utc = Some(utc_iso(SystemTime::now()));
                job.progress = None;
            }
            let event = json!({"event": "state", "job": job}).to_string();
            self.persist(id);
            let _ = self.stream(id).send(event);
        }
    }

    /// Cancel a job: a queued one at once, a running one once its hardware
    /// is safe. Returns its state after the request, or `None` if unknown.
    pub fn cancel(&mut self, id: &str) -> Option<State> {
        let state = self.jobs.get(id)?.state;
        match state {
            State::Queued => {
                self.set_state(
                    id,
                    State::Cancelled,
                    Some("cancelled before it started".into()),
                );
                Some(State::Cancelled)
            }
            State::Running => {
                if let Some(c) = self.cancels.get(id) {
                    let _ = c.send(true);
                }
                Some(State::Running)
            }
            other => Some(other),
        }
    }

    /// Stop every running job for shutdown; they stay resumable.
    pub fn shut_down(&mut self) {
        self.shutting_down = true;
        for c in self.cancels.values() {
            let _ = c.send(true);
        }
    }
}

/// Submit a job (already validated) and start what can start.
pub fn submit(shared: &Shared, job: Job) -> Job {
    {
        let mut s = shared.lock().expect("daemon lock");
        let id = job.id.clone();
        s.jobs.insert(id.clone(), job.clone());
        s.persist(&id);
    }
    schedule(shared);
    shared.lock().expect("daemon lock").jobs[&job.id].clone()
}

/// Start every queued job whose devices are free, in submission order; a
/// job never overtakes an earlier one waiting for the same device.
pub fn schedule(shared: &Shared) {
    let mut s = shared.lock().expect("daemon lock");
    if s.shutting_down {
        return;
    }
    let mut queued: Vec<Job> = s
        .jobs
        .values()
        .filter(|j| j.state == State::Queued)
        .cloned()
        .collect();
    queued.sort_by_key(|j| j.seq);
    let mut claimed: HashSet<String> = HashSet::new();
    for job in queued {
        let free = job
            .devices
            .iter()
            .all(|d| !s.busy.contains(d) && !claimed.contains(d));
        if !free {
            claimed.extend(job.devices.iter().cloned());
            continue;
        }
        for d in &job.devices {
            s.busy.insert(d.clone());
        }
        let (tx, rx) = watch::channel(false);
        s.cancels.insert(job.id.clone(), tx);
        if let Some(j) = s.jobs.get_mut(&job.id) {
            j.state = State::Running;
            // What it said while it waited ("resuming from its journal")
            // is over once it runs.
            j.message = None;
            j.started_utc
                .get_or_insert_with(|| utc_iso(SystemTime::now()));
        }
        s.persist(&job.id);
        s.running += 1;
        let stream = s.stream(&job.id);
        let _ = stream.send(json!({"event": "state", "job": s.jobs[&job.id]}).to_string());
        let shared = shared.clone();
        std::thread::spawn(move || run_job(shared, job, rx, stream));
    }
}

/// Reports progress into the job and out to its watchers.
struct Watchers {
    shared: Shared,
    id: String,
    stream: broadcast::Sender<String>,
    plan: Vec<PlannedSteps>,
    started: std::time::Instant,
    /// The campaign step this process began at (a resumed job skips the
    /// steps done before), so the pace counts only steps run here.
    first_step: Option<usize>,
}

impl Watchers {
    fn send(&self, event: &serde_json::Value) {
        let _ = self.stream.send(event.to_string());
    }
}

impl Observer for Watchers {
    fn protocol_started(&mut self, name: &str, kind: &str, steps: usize) {
        self.send(&json!({"event": "protocol", "protocol": name, "kind": kind, "steps": steps}));
    }

    fn step(&mut self, name: &str, index: usize, total: usize, what: &str) {
        let mut s = self.shared.lock().expect("daemon lock");
        let Some(j) = s.jobs.get_mut(&self.id) else {
            return;
        };
        let before: usize = self
            .plan
            .iter()
            .take_while(|p| p.protocol != name)
            .map(|p| p.steps)
            .sum();
        let campaign_steps: usize = self.plan.iter().map(|p| p.steps).sum();
        // A step with no total is a note on the current one (a retry).
        let campaign_step = if total == 0 {
            j.progress
                .as_ref()
                .map_or(before + index, |p| p.campaign_step)
        } else {
            before + index
        };
        let first = *self.first_step.get_or_insert(campaign_step);
        let elapsed = self.started.elapsed().as_secs_f64();
        let done_here = campaign_step.saturating_sub(first);
        let left_s = (done_here > 0).then(|| {
            elapsed / done_here as f64 * campaign_steps.saturating_sub(campaign_step) as f64
        });
        let progress = Progress {
            protocol: name.into(),
            step: index,
            total,
            what: what.into(),
            campaign_step,
            campaign_steps,
            elapsed_s: elapsed,
            left_s,
        };
        j.progress = Some(progress.clone());
        drop(s);
        self.send(&json!({"event": "step", "progress": progress}));
    }

    fn protocol_finished(&mut self, name: &str, ok: bool) {
        self.send(&json!({"event": "protocol_finished", "protocol": name, "ok": ok}));
    }

    fn run_dir(&mut self, dir: &Path) {
        let mut s = self.shared.lock().expect("daemon lock");
        if let Some(j) = s.jobs.get_mut(&self.id) {
            j.run_dir = Some(dir.to_path_buf());
        }
        s.persist(&self.id);
    }

    fn telemetry(
        &mut self,
        protocol: &str,
        trial: usize,
        layout: &rig_wire::Layout,
        samples: &[rig_wire::Sample],
    ) {
        self.shared
            .lock()
            .expect("daemon lock")
            .live
            .entry(self.id.clone())
            .or_default()
            .telemetry(protocol, trial, layout, samples);
        // For `rig watch` and scripts: every fifth sample (30 Hz) of time,
        // yaw and tail; the console's figures follow as `plot`.
        let series = |name: &str| -> Vec<f64> {
            layout
                .position(name)
                .map(|i| {
                    samples
                        .iter()
                        .step_by(5)
                        .map(|s| (s.values[i] * 1000.0).round() / 1000.0)
                        .collect()
                })
                .unwrap_or_default()
        };
        let time = &layout.fields[layout.time_field].name;
        self.send(&json!({"event": "telemetry", "protocol": protocol, "trial": trial, "samples": samples.len(),
                          "time_s": series(time), "yaw_deg": series("yawAngle"), "tail_deg": series("tailAngle")}));
    }

    fn journaled(&mut self, event: &rig_campaign::record::Event) {
        if let rig_campaign::record::Event::TrialDone(done) = event {
            let events = self
                .shared
                .lock()
                .expect("daemon lock")
                .live
                .entry(self.id.clone())
                .or_default()
                .trial_done(done);
            for e in &events {
                self.send(e);
            }
        }
    }

    fn trial_done(&mut self, protocol: &str, trial: usize, result: f64, unit: &str) {
        self.send(&json!({"event": "trial", "protocol": protocol, "trial": trial, "result": result, "unit": unit}));
    }
}

/// Run one job to its end on this thread.
fn run_job(
    shared: Shared,
    job: Job,
    cancel: watch::Receiver<bool>,
    stream: broadcast::Sender<String>,
) {
    // A job with a run directory goes on with it, from the run's own copies
    // of its campaign and station (checked against their hashes), never
    // from files that may have been edited since it started.
    let resume = job
        .run_dir
        .clone()
        .filter(|d| d.join(rig_campaign::record::JOURNAL).is_file());
    let loaded = match &resume {
        Some(dir) => load_run(dir)
            .map(|r| (r.campaign, r.station))
            .map_err(|e| e.to_string()),
        None => load_campaign(&job.campaign_file)
            .and_then(|c| load_station(&job.station_file).map(|s| (c, s)))
            .map_err(|e| e.to_string())
            .and_then(|(c, s)| {
                let now = rig_campaign::record::sha256_hex(c.text.as_bytes());
                match &job.campaign_sha256 {
                    Some(then) if *then != now => Err(format!(
                        "{} has changed since the job was submitted; submit it again to run it as it is now",
                        job.campaign_file.display()
                    )),
                    _ => Ok((c, s)),
                }
            }),
    };
    let outcome: Result<(PathBuf, String, u8), (State, String)> = match loaded {
        Err(e) => Err((State::Failed, e)),
        Ok((campaign, station)) => {
            let runs = shared.lock().expect("daemon lock").runs.clone();
            // A person is asked in the web console, and at the daemon's
            // terminal when it has one; the first answer counts.
            let mut desks: Vec<Arc<dyn Desk>> = vec![Arc::new(crate::live::JobDesk {
                shared: shared.clone(),
                job: job.id.clone(),
                stream: stream.clone(),
            })];
            if std::io::stdin().is_terminal() {
                desks.push(Arc::new(Terminal::shared()));
            }
            let options = RunOptions {
                out_root: runs,
                seed: None,
                resume,
                claims: Some(rig_report::paper::PAPER.to_string()),
                judge: Some(std::sync::Arc::new(rig_report::limits::LabJudge)),
                desks: Some(desks),
                ..RunOptions::default()
            };
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .start_paused(station.virtual_time())
                .build();
            match runtime {
                Err(e) => Err((State::Failed, e.to_string())),
                Ok(runtime) => {
                    let mut watchers = Watchers {
                        shared: shared.clone(),
                        id: job.id.clone(),
                        stream: stream.clone(),
                        plan: job.plan.clone(),
                        started: std::time::Instant::now(),
                        first_step: None,
                    };
                    let result = runtime.block_on(run_campaign(
                        &campaign,
                        &station,
                        &options,
                        &mut watchers,
                        &rig_analysis::trials::PaperTrials,
                        cancel,
                    ));
                    match result {
                        Ok(o) => {
                            let mut report = rig_report::finish_run(&o.dir)
                                .map(|a| {
                                    a.iter()
                                        .map(|a| a.summary.clone())
                                        .collect::<Vec<_>>()
                                        .join("; ")
                                })
                                .unwrap_or_else(|e| format!("report failed: {e}"));
                            for b in &o.breaches {
                                report.push_str(&format!("; outside its limit: {b}"));
                            }
                            Ok((o.dir.clone(), report, o.exit_code()))
                        }
                        Err(e) => {
                            // The data so far gets its report, which says
                            // in its first lines that the run is incomplete.
                            if let Some(dir) = e.run_dir() {
                                let _ = rig_report::finish_run(dir);
                            }
                            match e {
                                RunError::Interrupted { .. } => {
                                    Err((State::Cancelled, e.to_string()))
                                }
                                e => Err((State::Failed, e.to_string())),
                            }
                        }
                    }
                }
            }
        }
    };
    let mut s = shared.lock().expect("daemon lock");
    s.running -= 1;
    for d in &job.devices {
        s.busy.remove(d);
    }
    s.cancels.remove(&job.id);
    match outcome {
        Ok((dir, report, exit_code)) => {
            if let Some(j) = s.jobs.get_mut(&job.id) {
                j.run_dir = Some(dir);
                j.exit_code = Some(exit_code);
            }
            s.set_state(&job.id, State::Finished, Some(report));
        }
        Err((State::Cancelled, message)) if s.shutting_down => {
            // Shut down, not cancelled: it goes on where it stopped when the
            // daemon comes back.
            if let Some(j) = s.jobs.get_mut(&job.id) {
                j.state = State::Queued;
                j.message = Some(message);
            }
            s.persist(&job.id);
        }
        Err((state, message)) => s.set_state(&job.id, state, Some(message)),
    }
    s.forget_live_of_ended();
    let _ = stream.send(json!({"event": "end"}).to_string());
    drop(s);
    schedule(&shared);
}

/// On start: jobs that were running when the daemon died go back in the
/// queue (keeping their run directories, so they resume from the journal).
pub fn recover(shared: &Shared) -> usize {
    let mut s = shared.lock().expect("daemon lock");
    let stale: Vec<String> = s
        .jobs
        .values()
        .filter(|j| j.state == State::Running)
        .map(|j| j.id.clone())
        .collect();
    for id in &stale {
        if let Some(j) = s.jobs.get_mut(id) {
            j.state = State::Queued;
            j.message = Some("the daemon stopped while it ran; resuming from its journal".into());
        }
        s.persist(id);
    }
    stale.len()
}
