//! `rig run FILE`: run a campaign on a station (the emulated one unless told
//! otherwise), with progress per protocol, then write what the data supports
//! and print a summary and the run directory. Exit codes as DESIGN.md says.

use crate::table::Table;
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rig_campaign::runner::{Observer, RunError, RunOptions};
use rig_campaign::station::DEFAULT_STATION;
use rig_campaign::{load_campaign, load_station, run_campaign};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rig run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Campaign file (protocols/*.toml).
    file: PathBuf,
    /// Station file; default: the campaign's own, else the emulated station.
    #[arg(long)]
    station: Option<PathBuf>,
    /// Seed for everything random on an emulated station (default: the
    /// campaign's).
    #[arg(long)]
    seed: Option<u64>,
    /// Folder for run directories.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

/// Progress bars on a terminal, nothing elsewhere.
struct Bars {
    bar: Option<ProgressBar>,
    visible: bool,
}

impl Observer for Bars {
    fn protocol_started(&mut self, name: &str, kind: &str, steps: usize) {
        let bar = ProgressBar::new(steps as u64);
        bar.set_draw_target(if self.visible {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        bar.set_style(
            ProgressStyle::with_template("{prefix:>14} [{bar:30}] {pos}/{len} {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{name} ({kind})"));
        self.bar = Some(bar);
    }

    fn step(&mut self, _: &str, index: usize, _: usize, what: &str) {
        if let Some(bar) = &self.bar {
            bar.set_position(index as u64);
            bar.set_message(what.to_string());
        }
    }

    fn protocol_finished(&mut self, _: &str, ok: bool) {
        if let Some(bar) = self.bar.take() {
            if ok {
                bar.finish_with_message("done");
            } else {
                bar.abandon_with_message("stopped");
            }
        }
    }
}

/// Run a campaign.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let campaign = load_campaign(&args.file).context("loading the campaign")?;
    let station_path = args
        .station
        .clone()
        .or_else(|| campaign.station.clone())
        .unwrap_or_else(|| PathBuf::from(DEFAULT_STATION));
    let station = load_station(&station_path).context("loading the station")?;
    let options = RunOptions {
        out_root: args.out.clone(),
        seed: args.seed,
    };
    let virtual_time = station.all_emulated();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(virtual_time)
        .build()
        .context("starting the async runtime")?;
    let mut bars = Bars {
        bar: None,
        visible: !args.quiet && std::io::stderr().is_terminal(),
    };
    eprintln!(
        "rig run: {} ({} protocols) on station {}{}",
        campaign.name,
        campaign.protocols.len(),
        station.name,
        if virtual_time { ", virtual time" } else { "" }
    );
    let outcome = runtime.block_on(run_campaign(&campaign, &station, &options, &mut bars));
    let outcome = match outcome {
        Ok(o) => o,
        Err(e @ RunError::Protocol { .. }) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
        Err(e) => return Err(e).context("running the campaign"),
    };
    let artifacts = rig_report::finish_run(&outcome.dir).context("writing the results")?;
    let mut t = Table::new(&["protocol", "kind", "result"]);
    for r in &outcome.results {
        t.row(vec![r.name.clone(), r.kind.clone(), r.summary.clone()]);
    }
    print!("{}", t.render());
    for a in &artifacts {
        println!("{}: {}", a.path.display(), a.summary);
    }
    println!("run directory: {}", outcome.dir.display());
    Ok(ExitCode::SUCCESS)
}
