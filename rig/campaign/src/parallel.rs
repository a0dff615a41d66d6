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
use crate::store::{RunStore, file_written};
use crate::trials::Bench;
use rig_wire::{Layout, Sample};
use std::collections::{BTreeMap, BTreeSet};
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
        self.store
            .record(event.clone())
            .map_err(store_error(&dir))?;
        self.observer.journaled(&event);
        Ok(())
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

impl RunSink<'_> {
    /// Take several finished trials' effects as applying their buffers one
    /// after another would, with their data files made durable together:
    /// every file first placed whole under its name, then all of them made
    /// durable at once (one `syncfs` on Linux instead of two syncs a file),
    /// then each journal entry in the trials' order, each on disk before
    /// the next as always, and the observer told in between. A journal
    /// entry never names a file not yet durable; files placed but not
    /// journaled when a crash comes are written again by the resume. Stops
    /// at the first failure, with everything before it applied.
    fn commit(&mut self, batch: Vec<Buffer>) -> Result<(), RunError> {
        let dir = self.store.dir().to_path_buf();
        // Where the first failure is (trial, effect), and what it was.
        let mut failed: Option<((usize, usize), std::io::Error)> = None;
        let mut first_file = None;
        let mut folders = BTreeSet::new();
        'files: for (b, buffer) in batch.iter().enumerate() {
            for (e, effect) in buffer.0.iter().enumerate() {
                if let Effect::Data(file, bytes) = effect {
                    first_file.get_or_insert((b, e));
                    match self.store.place_data(file, bytes) {
                        Ok(folder) => {
                            folders.insert(folder);
                        }
                        Err(x) => {
                            failed = Some(((b, e), x));
                            break 'files;
                        }
                    }
                }
            }
        }
        if let (Some(at), false) = (first_file, folders.is_empty())
            && let Err(x) = self.store.make_durable(&folders)
        {
            // No file of the group is known durable: nothing from the first
            // file on is journaled.
            if failed.as_ref().is_none_or(|(f, _)| at < *f) {
                failed = Some((at, x));
            }
        }
        let end = failed.as_ref().map_or((usize::MAX, 0), |(at, _)| *at);
        for (b, buffer) in batch.into_iter().enumerate() {
            for (e, effect) in buffer.0.into_iter().enumerate() {
                if (b, e) >= end {
                    break;
                }
                let journaled = match effect {
                    Effect::Record(event) => {
                        let recorded = self.store.record((*event).clone());
                        if recorded.is_ok() {
                            self.observer.journaled(&event);
                        }
                        recorded
                    }
                    Effect::Data(file, bytes) => self.store.record(file_written(&file, &bytes)),
                    Effect::Step(p, i, n, what) => {
                        self.observer.step(&p, i, n, &what);
                        Ok(())
                    }
                    Effect::Telemetry(p, i, layout, samples) => {
                        self.observer.telemetry(&p, i, &layout, &samples);
                        Ok(())
                    }
                    Effect::TrialDone(p, i, v, unit) => {
                        self.observer.trial_done(&p, i, v, &unit);
                        Ok(())
                    }
                };
                journaled.map_err(store_error(&dir))?;
            }
        }
        match failed {
            Some((_, x)) => Err(store_error(&dir)(x)),
            None => Ok(()),
        }
    }
}

/// How many trials to run at once by default: one per core.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The most trials one group commit takes, and how long (wall time) the
/// run waits for the next finished trial before it commits fewer.
const GROUP: usize = 16;
const GROUP_WAIT: Duration = Duration::from_millis(20);

/// What one trial returned, with its effects and its virtual duration.
type Done<T> = (Result<T, RunError>, Buffer, Duration);

/// A finished trial and its place in the order.
type Finished<T> = (usize, Done<T>);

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
    // A person answers one prompt at a time, in the order a serial run
    // would put them.
    if jobs <= 1 || !cx.station.virtual_time() || cx.station.operator.person {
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
                    if tx.send((k, run_alone(env, job, item))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        // Take the trials in order as they finish (a later one waits), in
        // groups of up to GROUP trials, or what is ready when the next does
        // not come within GROUP_WAIT: their files made durable by one sync
        // instead of two a file.
        let mut waiting = BTreeMap::new();
        let mut out = Vec::with_capacity(items.len());
        let ready = |waiting: &BTreeMap<usize, Done<T>>, from| {
            let mut n = 0;
            while let Some((result, ..)) = waiting.get(&(from + n)) {
                n += 1;
                if result.is_err() {
                    return (n, true);
                }
            }
            (n, false)
        };
        while let Ok((k, done)) = rx.recv() {
            waiting.insert(k, done);
            let deadline = std::time::Instant::now() + GROUP_WAIT;
            loop {
                let (n, failed) = ready(&waiting, out.len());
                if n >= GROUP || failed || out.len() + n == items.len() {
                    break;
                }
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                match rx.recv_timeout(left) {
                    Ok((k, done)) => {
                        waiting.insert(k, done);
                    }
                    Err(_) => break,
                }
            }
            // Everything ready, in groups of at most GROUP.
            loop {
                let (n, _) = ready(&waiting, out.len());
                if n == 0 {
                    break;
                }
                let (mut batch, mut results) = (Vec::new(), Vec::new());
                for k in out.len()..out.len() + n.min(GROUP) {
                    let Some((result, buffer, took)) = waiting.remove(&k) else {
                        break;
                    };
                    virtual_time += took;
                    batch.push(buffer);
                    results.push(result);
                }
                let taken = sink
                    .commit(batch)
                    .and_then(|()| results.into_iter().try_for_each(|r| r.map(|v| out.push(v))));
                if let Err(e) = taken {
                    stop.store(true, Ordering::Relaxed);
                    return Err(e);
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
fn run_alone<T, J>(env: &TrialEnv<'_>, job: &J, item: usize) -> Done<T>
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Journal, RunFailed};
    use crate::runner::Quiet;
    use std::time::SystemTime;

    fn note(text: &str) -> Event {
        Event::RunFailed(RunFailed { error: text.into() })
    }

    /// What a trial `i` of the test does: a journal entry, its file, a
    /// progress step; `bad` names a file no run may write.
    fn trial(i: usize, bad: bool) -> Buffer {
        let mut b = Buffer::default();
        b.record(note(&format!("trial {i} started"))).unwrap();
        let file = if bad {
            "../outside.csv".to_string()
        } else {
            format!("p/trial-{i}.csv")
        };
        b.write_data(&file, format!("t,{i}\n").as_bytes()).unwrap();
        b.step("p", i, 4, "done");
        b.record(note(&format!("trial {i} done"))).unwrap();
        b
    }

    /// Counts what the observer heard.
    #[derive(Default)]
    struct Heard(Vec<usize>);
    impl Observer for Heard {
        fn protocol_started(&mut self, _: &str, _: &str, _: usize) {}
        fn step(&mut self, _: &str, index: usize, _: usize, _: &str) {
            self.0.push(index);
        }
        fn protocol_finished(&mut self, _: &str, _: bool) {}
    }

    fn journal_lines(store: &RunStore) -> Vec<String> {
        Journal::read(store.dir())
            .unwrap()
            .entries
            .iter()
            .map(|e| match &e.event {
                Event::RunFailed(f) => f.error.clone(),
                Event::FileWritten(f) => format!("file {}", f.path),
                other => format!("{other:?}"),
            })
            .collect()
    }

    /// A group commit of several trials journals exactly what taking them
    /// one at a time does, files included; a trial whose file cannot be
    /// written stops it there: what came before it is journaled and on
    /// disk, nothing after it is, and the observer hears only of that.
    #[test]
    fn a_group_commit_is_one_trial_after_another_up_to_a_failure() {
        let root = std::env::temp_dir().join(format!("rig-commit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let mut one = RunStore::create(&root.join("one"), "t", SystemTime::now()).unwrap();
        let mut quiet = Quiet;
        for i in 0..3 {
            let mut sink = RunSink {
                store: &mut one,
                observer: &mut quiet,
            };
            // As the serial path takes them: each effect straight in.
            for effect in trial(i, false).0 {
                match effect {
                    Effect::Record(e) => sink.record(*e).unwrap(),
                    Effect::Data(file, bytes) => sink.write_data(&file, &bytes).unwrap(),
                    _ => {}
                }
            }
        }
        let mut group = RunStore::create(&root.join("group"), "t", SystemTime::now()).unwrap();
        let mut sink = RunSink {
            store: &mut group,
            observer: &mut quiet,
        };
        sink.commit((0..3).map(|i| trial(i, false)).collect())
            .unwrap();
        assert_eq!(journal_lines(&one), journal_lines(&group));
        assert_eq!(journal_lines(&group).len(), 9);
        for i in 0..3 {
            let file = group.dir().join(format!("p/trial-{i}.csv"));
            assert_eq!(std::fs::read(&file).unwrap(), format!("t,{i}\n").as_bytes());
        }

        let mut failing = RunStore::create(&root.join("failing"), "t", SystemTime::now()).unwrap();
        let mut heard = Heard::default();
        let mut sink = RunSink {
            store: &mut failing,
            observer: &mut heard,
        };
        let batch = vec![trial(0, false), trial(1, true), trial(2, false)];
        let e = sink.commit(batch).unwrap_err();
        assert!(e.to_string().contains("outside.csv"), "{e}");
        assert_eq!(
            journal_lines(&failing),
            [
                "trial 0 started",
                "file p/trial-0.csv",
                "trial 0 done",
                "trial 1 started"
            ]
        );
        assert_eq!(heard.0, [0], "the observer hears only what was journaled");
        assert!(!failing.dir().join("p/trial-2.csv").exists());
        std::fs::remove_dir_all(root).ok();
    }
}
