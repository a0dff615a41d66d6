//! `rig replay CAPTURE --run DIR`: play a capture of a robot link back to
//! the driver and run the captured run's campaign again (its own copies of
//! campaign and station, its seed) without hardware, on a paused clock that
//! keeps the capture's timing; then compare the new journal with the
//! captured run's, event by event, leaving out only what the clock and the
//! build stamp (times, versions, source paths). Exit 0 when they match,
//! 1 when they do not, saying where.

use crate::signals::shutdown_signal;
use anyhow::{Context, Result, bail};
use clap::Args;
use rig_analysis::trials::PaperTrials;
use rig_campaign::record::{Event, Journal};
use rig_campaign::runner::{Quiet, RunOptions};
use rig_campaign::station::RobotLocation;
use rig_campaign::{load_run, run_campaign};
use rig_devices::capture::read_capture;
use serde_json::Value;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

/// Options of `rig replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// A capture file (`rig run --capture FILE`).
    capture: PathBuf,
    /// The run directory the capture was made with.
    #[arg(long, value_name = "DIR")]
    run: PathBuf,
    /// Folder for the replay's own run directory.
    #[arg(long, default_value = "runs/replays")]
    out: PathBuf,
}

/// An event as JSON without what a replay cannot reproduce: wall-clock
/// times (a read-back's duration among them), the build, and the paths the
/// inputs were copied from.
fn comparable(event: &Event) -> Option<Value> {
    if matches!(
        event,
        Event::RunResumed(_) | Event::StaleLockTakenOver(_) | Event::TornLineSetAside(_)
    ) {
        return None;
    }
    let mut v = serde_json::to_value(event).ok()?;
    let obj = v.as_object_mut()?;
    for key in ["rig_version", "git_commit", "elapsed_s"] {
        obj.remove(key);
    }
    if let Some(Value::Object(readback)) = obj.get_mut("readback") {
        // How long the read-back took is the clock's; its bytes are not.
        readback.remove("seconds");
        readback.remove("line_fill");
    }
    if let Some(Value::Array(inputs)) = obj.get_mut("inputs") {
        for input in inputs {
            if let Some(i) = input.as_object_mut() {
                i.remove("source");
                i.remove("source_sha256");
            }
        }
    }
    Some(v)
}

fn events(journal: &Journal) -> Vec<Value> {
    journal.events().filter_map(comparable).collect()
}

fn short(v: &Value) -> String {
    let text = v.to_string();
    if text.chars().count() > 300 {
        format!("{}…", text.chars().take(300).collect::<String>())
    } else {
        text
    }
}

/// Replay a capture.
pub fn run(args: ReplayArgs) -> Result<ExitCode> {
    let capture = read_capture(&args.capture)?;
    let recorded = load_run(&args.run)?;
    let Some(RobotLocation::Serial(port)) = recorded.station.robot.as_ref().map(|r| &r.location)
    else {
        bail!(
            "{}: its station {} has no serial robot, so no capture belongs to it",
            args.run.display(),
            recorded.station.name
        );
    };
    eprintln!(
        "rig replay: {} ({} records, {} from {} at {} baud) into {}",
        args.capture.display(),
        capture.records.len(),
        capture.header.started_utc,
        capture.header.port,
        capture.header.baud,
        recorded.campaign.name
    );
    if capture.header.port != port.port || capture.header.baud != port.baud {
        eprintln!(
            "rig replay: note: the run's station names {} at {} baud",
            port.port, port.baud
        );
    }
    let options = RunOptions {
        out_root: args.out.clone(),
        seed: Some(recorded.seed),
        claims: recorded.claims.clone(),
        replay: Some(Arc::new(capture)),
        judge: Some(Arc::new(rig_report::limits::LabJudge)),
        ..RunOptions::default()
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .context("starting the async runtime")?;
    let outcome = runtime.block_on(async {
        let (stop, cancel) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            shutdown_signal().await;
            let _ = stop.send(true);
        });
        let mut quiet = Quiet;
        run_campaign(
            &recorded.campaign,
            &recorded.station,
            &options,
            &mut quiet,
            &PaperTrials,
            cancel,
        )
        .await
    });
    let dir = match &outcome {
        Ok(o) => o.dir.clone(),
        Err(e) => match e.run_dir() {
            Some(d) => d.to_path_buf(),
            None => return Err(anyhow::anyhow!("{e}")).context("replaying"),
        },
    };
    if let Err(e) = &outcome {
        eprintln!("rig replay: the replayed run stopped: {e}");
    }
    let replayed = Journal::read(&dir).context("reading the replay's journal")?;
    let (a, b) = (events(&recorded.journal), events(&replayed));
    let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
    match first_difference {
        None if a.len() == b.len() => {
            println!(
                "replay matches the captured run's journal: {} events ({})",
                a.len(),
                dir.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        None => {
            println!(
                "replay differs: the captured run has {} events, the replay {} ({})",
                a.len(),
                b.len(),
                dir.display()
            );
            Ok(ExitCode::from(1))
        }
        Some(i) => {
            println!(
                "replay differs at event {} of {}:\n  captured: {}\n  replayed: {}\n({})",
                i + 1,
                a.len(),
                short(&a[i]),
                short(&b[i]),
                dir.display()
            );
            Ok(ExitCode::from(1))
        }
    }
}
