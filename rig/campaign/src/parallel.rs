//! Trials on every core: the robot protocols' trials (a battery's, the slope
//! bisections) are independent on the emulated station (each its own seed
//! and its own fresh twin), so `robot_run` hands them here to run several
//! at once, each in a paused runtime of its own on a thread of its own.
//!
//! What a trial does to the run (journal entries, telemetry files, progress)
//! goes to a [`TrialSink`]: straight into the run when trials run one at a
//! time, or into a buffer that the run takes in the trials' order when they
//! run in parallel. The virtual clock then moves on by each trial's own
//! virtual duration, so the journal, the files and the run's elapsed time
//! are byte for byte what one trial at a time gives, for any number of jobs.

use crate::protocols::Evaluator;
use crate::record::Event;
use crate::runner::{Context, Observer, RunError, store_error};
use crate::station::{RetryPolicy, Station};
use crate::store::RunStore;
use crate::trials::Bench;
use rig_wire::{Layout, Sample};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;
use tokio::sync::watch;

/// What a trial needs of its run besides a robot.
pub(crate) struct TrialEnv<'s> {
    pub(crate) station: &'s Station,
    pub(crate) evaluator: &'s dyn Evaluator,
    pub(crate) cancel: watch::Receiver<bool>,
    pub(crate) seed: u64,
    pub(crate) dir: PathBuf,
}

impl TrialEnv<'_> {
    /// The station's retry policy.
    pub(crate) fn retry_policy(&self) -> RetryPolicy {
        self.station
            .robot
            .as_ref()
            .map(|r| r.retry)
            .unwrap_or_default()
    }
}

/// Where a trial's journal entries, data files and progress go.
pub(crate) trait TrialSink {
    fn record(&mut self, event: Event) -> Result<(), RunError>;
    fn write_data(&mut self, file: &str, bytes: &[u8]) -> Result<(), RunError>;
    fn step(&mut self, protocol: &str, index: usize, total: usize, what: &str);
    fn telemetry(&mut self, protocol: &str, index: usize, layout: &Layout, samples: &[Sample]);
    fn trial_done(&mut self, protocol: &str, index: usize, value: f64, unit: &str);
}

/// The run itself: its store and its observer.
pub(crate) struct RunSink<'a> {
    pub(crate) store: &'a mut RunStore,
    pub(crate) observer: &'a mut dyn Observer,
}

impl TrialSink for RunSink<'_> {
    fn record(&mut self, event: Event) -> Result<(), RunError> {
        let dir = self.store.dir().to_path_buf();
        self.store.record(event).map_err(store_error(&dir))
    }
    fn write_data(&mut self, file: &str, bytes: &[u8]) -> Result<(), RunError> {
        let dir = self.store.dir().to_path_buf();
        self.store
            .write_data(file, bytes)
            .map(|_| ())
            .map_err(store_error(&dir))
    }
    fn step(&mut self, protocol: &str, index: usize, total: usize, what: &str) {
        self.observer.step(protocol, index, total, what);
    }
    fn telemetry(&mut self, protocol: &str, index: usize, layout: &Layout, samples: &[Sample]) {
        self.observer.telemetry(protocol, index, layout, samples);
    }
    fn trial_done(&mut self, protocol: &str, index: usize, value: f64, unit: &str) {
        self.observer.trial_done(protocol, index, value, unit);
    }
}

/// One thing a trial did to its run, kept until the run takes it.
enum Effect {
    Record(Box<Event>),
    Data(String, Vec<u8>),
    Step(String, usize, usize, String),
    Telemetry(String, usize, Layout, Vec<Sample>),
    TrialDone(String, usize, f64, String),
}

/// A trial's effects, in the order it had them.
#[derive(Default)]
struct Buffer(Vec<Effect>);

impl TrialSink for Buffer {
    fn record(&mut self, event: Event) -> Result<(), RunError> {
        self.0.push(Effect::Record(Box::new(event)));
        Ok(())
    }
    fn write_data(&mut self, file: &str, bytes: &[u8]) -> Result<(), RunError> {
        self.0.push(Effect::Data(file.to_string(), bytes.to_vec()));
        Ok(())
    }
    fn step(&mut self, protocol: &str, index: usize, total: usize, what: &str) {
        self.0
            .push(Effect::Step(protocol.into(), index, total, what.into()));
    }
    fn telemetry(&mut self, protocol: &str, index: usize, layout: &Layout, samples: &[Sample]) {
        self.0.push(Effect::Telemetry(
            protocol.into(),
            index,
            layout.clone(),
            samples.to_vec(),
        ));
    }
    fn trial_done(&mut self, protocol: &str, index: usize, value: f64, unit: &str) {
        self.0.push(Effect::TrialDone(
            protocol.into(),
            index,
            value,
            unit.into(),
        ));
    }
}

impl Buffer {
    /// Hand every effect to `sink`, in order; the first that fails stops it.
    fn apply(self, sink: &mut dyn TrialSink) -> Result<(), RunError> {
        for effect in self.0 {
            match effect {
                Effect::Record(e) => sink.record(*e)?,
                Effect::Data(file, bytes) => sink.write_data(&file, &bytes)?,
                Effect::Step(p, i, n, what) => sink.step(&p, i, n, &what),
                Effect::Telemetry(p, i, layout, samples) => {
                    sink.telemetry(&p, i, &layout, &samples)
                }
                Effect::TrialDone(p, i, v, unit) => sink.trial_done(&p, i, v, &unit),
            }
        }
        Ok(())
    }
}

/// How many trials to run at once by default: one per core.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// What one trial returned, with its effects and its virtual duration.
type Finished<T> = (usize, Result<T, RunError>, Buffer, Duration);

/// Run `job` for each of `items` (in order as far as the run can tell):
/// one at a time in this runtime, or on up to `cx.jobs` threads when the
/// station is emulated in virtual time. Stops at the first error, after
/// the effects of the trials before it and of the failing one.
pub(crate) async fn each_trial<T, J>(
    cx: &mut Context<'_, '_>,
    items: &[usize],
    job: J,
) -> Result<Vec<T>, RunError>
where
    T: Send,
    J: AsyncFn(&TrialEnv<'_>, &mut Bench<'_>, &mut dyn TrialSink, usize) -> Result<T, RunError>
        + Sync,
{
    let env = cx.trial_env();
    let jobs = cx.jobs.min(items.len());
    if jobs <= 1 || !cx.station.virtual_time() {
        let mut out = Vec::with_capacity(items.len());
        for &item in items {
            let mut sink = RunSink {
                store: &mut *cx.store,
                observer: &mut *cx.observer,
            };
            out.push(job(&env, &mut *cx.bench, &mut sink, item).await?);
        }
        return Ok(out);
    }
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::channel::<Finished<T>>();
    let mut virtual_time = Duration::ZERO;
    let mut sink = RunSink {
        store: &mut *cx.store,
        observer: &mut *cx.observer,
    };
    let outcome = std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (env, job, next, stop) = (&env, &job, &next, &stop);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&item) = items.get(k) else { break };
                    let finished = run_alone(env, job, item);
                    if tx.send((k, finished.0, finished.1, finished.2)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        // Take the trials in order as they finish; a later one waits.
        let mut waiting = BTreeMap::new();
        let mut out = Vec::with_capacity(items.len());
        for (k, result, buffer, took) in rx {
            waiting.insert(k, (result, buffer, took));
            while let Some((result, buffer, took)) = waiting.remove(&out.len()) {
                virtual_time += took;
                let taken = buffer.apply(&mut sink).and(result);
                match taken {
                    Ok(value) => out.push(value),
                    Err(e) => {
                        stop.store(true, Ordering::Relaxed);
                        return Err(e);
                    }
                }
            }
        }
        Ok(out)
    });
    // The run's clock moves on as if the trials had run one after another.
    tokio::time::advance(virtual_time).await;
    outcome
}

/// One trial in a paused runtime of its own, with a bench of its own.
fn run_alone<T, J>(
    env: &TrialEnv<'_>,
    job: &J,
    item: usize,
) -> (Result<T, RunError>, Buffer, Duration)
where
    J: AsyncFn(&TrialEnv<'_>, &mut Bench<'_>, &mut dyn TrialSink, usize) -> Result<T, RunError>,
{
    let mut buffer = Buffer::default();
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            let e = RunError::Station(format!("a runtime for a parallel trial: {e}"));
            return (Err(e), buffer, Duration::ZERO);
        }
    };
    let mut bench = Bench::new(env.station);
    let (result, took) = runtime.block_on(async {
        let start = tokio::time::Instant::now();
        let result = job(env, &mut bench, &mut buffer, item).await;
        (result, start.elapsed())
    });
    (result, buffer, took)
}
