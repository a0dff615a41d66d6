//! `rig run FILE` and `rig run --resume DIR`: run a campaign on a station
//! (the emulated one unless told otherwise), with progress per protocol and
//! trial, then write what the data supports and print a summary and the run
//! directory. Ctrl-C or SIGTERM stops the robot and releases the brake
//! before the command exits, and says so. `rig check FILE` validates.

use crate::signals::cancel_on_shutdown;
use crate::table::Table;
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rig_analysis::results::{load_results, summarize};
use rig_analysis::trials::PaperTrials;
use rig_campaign::record::{Journal, Standing};
use rig_campaign::runner::{Observer, RunError, RunOptions};
use rig_campaign::station::default_station;
use rig_campaign::{Campaign, Station, load_campaign, load_run, load_station, run_campaign};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `rig run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Campaign file (protocols/*.toml).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    file: Option<PathBuf>,
    /// Go on with an interrupted run from its first trial not in the journal.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Station file; default: the campaign's own, else the emulated station.
    #[arg(long, conflicts_with = "resume")]
    station: Option<PathBuf>,
    /// Seed for everything random on an emulated station (default: the
    /// campaign's).
    #[arg(long, conflicts_with = "resume")]
    seed: Option<u64>,
    /// Run the campaign once per seed (`1..20`, both ends included, or
    /// `3,5,8`) and write each claim's verdict share over the runs
    /// (stability.md) beside the run directories.
    #[arg(long, conflicts_with_all = ["resume", "seed"], value_parser = parse_seeds)]
    seeds: Option<Seeds>,
    /// Folder for run directories.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
    /// Record every byte of the robot's serial link, both ways with times,
    /// to this new file (docs/capture-format.md); `rig replay` plays it
    /// back.
    #[arg(long, value_name = "FILE", conflicts_with = "seeds")]
    capture: Option<PathBuf>,
    /// Write the run's limits and claims as JUnit XML to this file, for a
    /// CI system's test results (written whether the run held its limits
    /// or not).
    #[arg(long, value_name = "FILE", conflicts_with = "seeds")]
    junit: Option<PathBuf>,
    /// Trials to run at once on an emulated station in virtual time
    /// (default: one per core; a station with real devices runs one at a
    /// time). The run is the same, file for file, for any number.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=256))]
    jobs: Option<u16>,
    /// Run shard K of N of a sweep: FILE is then a sweep file (sweeps/*.toml),
    /// and its cells go under --out/<sweep name>/cells/. A shard run again
    /// goes on where it stopped.
    #[arg(long, value_name = "K/N", conflicts_with_all = ["resume", "seed", "seeds", "station", "capture", "junit"])]
    shard: Option<rig_sweep::plan::ShardOf>,
}

/// A list of seeds.
#[derive(Debug, Clone)]
pub struct Seeds(Vec<u64>);

fn parse_seeds(text: &str) -> Result<Seeds, String> {
    let bad = || format!("--seeds {text}: give a range like 1..20 or a list like 3,5,8");
    let seeds: Vec<u64> = match text.split_once("..") {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            if a > b || b - a >= 1000 {
                return Err(format!(
                    "--seeds {text}: the range must run upwards and hold at most 1000 seeds"
                ));
            }
            (a..=b).collect()
        }
        None => text
            .split(',')
            .map(|s| s.trim().parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?,
    };
    if seeds.is_empty() {
        return Err(bad());
    }
    Ok(Seeds(seeds))
}

/// Options of `rig report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A run directory made by `rig run`.
    dir: PathBuf,
    /// Also write its limits and claims as JUnit XML to this file.
    #[arg(long, value_name = "FILE")]
    junit: Option<PathBuf>,
}

/// (Re)write a run's report and everything its data supports. Exit 1 when
/// the run fell outside one of its campaign's limits, as `rig run` does.
pub fn report(args: ReportArgs) -> Result<ExitCode> {
    let artifacts = rig_report::finish_run(&args.dir)?;
    for a in &artifacts {
        println!("{}: {}", a.path.display(), a.summary);
    }
    let outside = print_limits(&args.dir)?;
    if let Some(file) = &args.junit {
        write_junit(&args.dir, file)?;
    }
    Ok(ExitCode::from(u8::from(outside > 0)))
}

/// Refuse, before anything runs, a JUnit file that could not be written or
/// would land inside the run resumed.
fn junit_target(file: &Path, resume: Option<&Path>) -> Result<()> {
    if file.is_dir() {
        bail!("--junit {}: is a folder; give a file name", file.display());
    }
    if let Some(dir) = resume
        && rig_report::compare::inside(file, dir)
    {
        bail!(
            "--junit {}: inside the run directory {}; give a file outside it",
            file.display(),
            dir.display()
        );
    }
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(file)
        .map(drop)
        .with_context(|| format!("--junit {}: cannot be written", file.display()))
}

/// Write the JUnit file and say so.
fn write_junit(dir: &Path, file: &Path) -> Result<()> {
    let failed = rig_report::write_junit(dir, file)
        .with_context(|| format!("writing the JUnit file {}", file.display()))?;
    println!(
        "{}: JUnit XML: {} limit cases failing; {} of the paper's claims inconsistent, held-out predictions and model figures together (only the limits set the exit status)",
        file.display(),
        failed.limits,
        failed.claims
    );
    Ok(())
}

/// Print the run's limit checks as a table; how many failed. A run whose
/// campaign states limits but which did not finish (so never checked them)
/// counts as one failure.
fn print_limits(dir: &Path) -> Result<usize> {
    let journal = Journal::read(dir).with_context(|| format!("reading {}", dir.display()))?;
    let checks = journal.limit_checks();
    if checks.is_empty() {
        let states_limits = rig_campaign::load_run(dir)
            .is_ok_and(|run| rig_campaign::limits::has_limits(&run.campaign));
        if states_limits && journal.standing() != Standing::Finished {
            println!("limits: not checked, the run did not finish");
            return Ok(1);
        }
        return Ok(0);
    }
    let mut t = Table::new(&["limit on", "condition", "limit", "measured", "held"]);
    for c in &checks {
        t.row(vec![
            c.protocol.clone().unwrap_or_else(|| "claims".into()),
            c.condition.clone(),
            c.limit.clone(),
            rig_report::limits::measured(c),
            if c.passed { "yes" } else { "NO" }.into(),
        ]);
    }
    print!("{}", t.render());
    let failed = checks.iter().filter(|c| !c.passed).count();
    println!(
        "limits: {} checked, {} held, {failed} outside",
        checks.len(),
        checks.len() - failed
    );
    Ok(failed)
}

/// Options of `rig check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// A campaign or station file.
    file: PathBuf,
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
            ProgressStyle::with_template("{prefix:>34} [{bar:30}] {pos}/{len} {msg}")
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
    if let (Some(of), Some(file)) = (args.shard, &args.file) {
        return crate::sweep_cmd::run_one_shard(file, of, &args.out, args.jobs);
    }
    let (campaign, station, seed) = match (&args.file, &args.resume) {
        (_, Some(dir)) => {
            let run = load_run(dir)?;
            (run.campaign, run.station, run.seed)
        }
        (Some(file), None) => {
            let campaign = load_campaign(file).context("loading the campaign")?;
            let station = match (&args.station, campaign.load_named_station()) {
                (Some(path), _) => load_station(path).context("loading the station")?,
                (None, Some(named)) => named.map_err(anyhow::Error::msg)?,
                (None, None) => load_station(&default_station(&campaign.source))
                    .context("loading the default station")?,
            };
            let seed = args.seed.unwrap_or(campaign.seed);
            (campaign, station, seed)
        }
        (None, None) => bail!("give a campaign file, or --resume DIR"),
    };
    if let Some(file) = &args.junit {
        junit_target(file, args.resume.as_deref())?;
    }
    campaign
        .check_station(&station)
        .map_err(anyhow::Error::msg)?;
    if let Some(path) = &args.capture
        && !matches!(
            station.robot.as_ref().map(|r| &r.location),
            Some(rig_campaign::station::RobotLocation::Serial(_))
        )
    {
        bail!(
            "--capture {}: station {} has no serial robot to capture; capture an emulated robot's link with `rig emulate robot --pty --capture FILE` and a serial station naming its PTY",
            path.display(),
            station.name
        );
    }
    if let Some(Seeds(seeds)) = &args.seeds {
        return run_seeds(&args, &campaign, &station, seeds);
    }
    let options = RunOptions {
        out_root: args.out.clone(),
        seed: Some(seed),
        resume: args.resume.clone(),
        claims: Some(rig_report::paper::PAPER.to_string()),
        capture: args.capture.clone(),
        replay: None,
        judge: Some(std::sync::Arc::new(rig_report::limits::LabJudge)),
        jobs: args.jobs.map_or(0, usize::from),
        desks: None,
        durability: Default::default(),
    };
    let virtual_time = station.virtual_time();
    let mut bars = Bars {
        bar: None,
        // A person's prompts go to the terminal too: no bar draws over them.
        visible: !args.quiet && std::io::stderr().is_terminal() && !station.operator.person,
    };
    eprintln!(
        "rig run: {} ({}) on station {}{}, seed {seed}",
        campaign.name,
        crate::table::count(campaign.protocols.len(), "protocol"),
        station.name,
        if virtual_time { ", virtual time" } else { "" }
    );
    let outcome = match run_stoppable(&campaign, &station, &options, &mut bars)? {
        Ok(o) => o,
        Err(e) => {
            // A run that stopped part-way still gets its report (saying so
            // in its first lines) and a summary of what it has.
            if let Some(dir) = e.run_dir() {
                if let Ok(artifacts) = rig_report::finish_run(dir) {
                    let _ = print_summary(dir);
                    for a in &artifacts {
                        println!("{}: {}", a.path.display(), a.summary);
                    }
                }
                if let Some(file) = &args.junit {
                    let _ = write_junit(dir, file);
                }
                print_standing(dir);
            }
            return match e {
                RunError::Protocol { .. } | RunError::Interrupted { .. } => {
                    eprintln!("rig run: {e}");
                    Ok(ExitCode::from(2))
                }
                e => Err(e).context("running the campaign"),
            };
        }
    };
    let artifacts = rig_report::finish_run(&outcome.dir).context("writing the results")?;
    let mut t = Table::new(&["protocol", "kind", "ran"]);
    for r in &outcome.results {
        t.row(vec![r.name.clone(), r.kind.clone(), r.summary.clone()]);
    }
    println!("{}", t.render());
    print_summary(&outcome.dir)?;
    for a in &artifacts {
        println!("{}: {}", a.path.display(), a.summary);
    }
    print_limits(&outcome.dir)?;
    println!("run directory: {}", outcome.dir.display());
    for b in &outcome.breaches {
        eprintln!("rig run: outside its limit: {b}");
    }
    // Last, so that a JUnit file that cannot be written (checked before
    // the run, but a disk can fill) loses nothing said above.
    if let Some(file) = &args.junit {
        write_junit(&outcome.dir, file)?;
    }
    Ok(ExitCode::from(outcome.exit_code()))
}

/// Say, on standard error, how an unfinished run stands and what it lacks.
fn print_standing(dir: &Path) {
    let Ok(journal) = Journal::read(dir) else {
        return;
    };
    let how = match journal.standing() {
        Standing::Finished => return,
        Standing::Failed(_) => "FAILED",
        Standing::Interrupted(_) => "INTERRUPTED",
        Standing::Incomplete => "INCOMPLETE",
    };
    let missing = journal.missing();
    eprintln!(
        "rig run: the run is {how}; missing: {}",
        if missing.is_empty() {
            "nothing planned (only its end)".to_string()
        } else {
            missing.join("; ")
        }
    );
}

/// Run `campaign` on `station` on a runtime of its own (paused on a
/// virtual-time station), stopped safely by Ctrl-C or SIGTERM.
fn run_stoppable(
    campaign: &Campaign,
    station: &Station,
    options: &RunOptions,
    observer: &mut Bars,
) -> Result<Result<rig_campaign::RunOutcome, RunError>> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(station.virtual_time())
        .build()
        .context("starting the async runtime")?;
    let cancel = cancel_on_shutdown();
    Ok(runtime.block_on(run_campaign(
        campaign,
        station,
        options,
        observer,
        &PaperTrials,
        cancel,
    )))
}

/// Run `campaign` once per seed, quietly, then the stability table.
fn run_seeds(
    args: &RunArgs,
    campaign: &Campaign,
    station: &Station,
    seeds: &[u64],
) -> Result<ExitCode> {
    if !station.virtual_time() {
        bail!("--seeds runs the campaign many times: give an emulated station in virtual time");
    }
    let first = seeds[0];
    let last = seeds[seeds.len() - 1];
    let sweep = args
        .out
        .join(format!("{}-seeds-{first}-{last}", campaign.name));
    std::fs::create_dir_all(&sweep).with_context(|| format!("creating {}", sweep.display()))?;
    let mut dirs = Vec::new();
    for (i, &seed) in seeds.iter().enumerate() {
        let options = RunOptions {
            out_root: sweep.clone(),
            seed: Some(seed),
            resume: None,
            claims: Some(rig_report::paper::PAPER.to_string()),
            judge: Some(std::sync::Arc::new(rig_report::limits::LabJudge)),
            jobs: args.jobs.map_or(0, usize::from),
            ..RunOptions::default()
        };
        let mut quiet = Bars {
            bar: None,
            visible: false,
        };
        let outcome = match run_stoppable(campaign, station, &options, &mut quiet)? {
            Ok(o) => o,
            Err(e) => {
                eprintln!("rig run: seed {seed}: {e}");
                return Ok(ExitCode::from(2));
            }
        };
        let artifacts = rig_report::finish_run(&outcome.dir).context("writing the results")?;
        let summary = artifacts
            .iter()
            .find(|a| a.path.ends_with("report.md"))
            .map_or(String::new(), |a| a.summary.clone());
        eprintln!("seed {seed} ({} of {}): {summary}", i + 1, seeds.len());
        dirs.push(outcome.dir);
    }
    for a in rig_report::stability::write_stability(&dirs, seeds, &sweep)? {
        println!("{}: {}", a.path.display(), a.summary);
    }
    println!("sweep directory: {}", sweep.display());
    Ok(ExitCode::SUCCESS)
}

/// The per-condition table of the run in `dir`.
fn print_summary(dir: &Path) -> Result<()> {
    let rows = load_results(&dir.join("results.csv")).map_err(anyhow::Error::msg)?;
    let summary = summarize(&rows);
    let mut t = Table::new(&[
        "protocol",
        "condition",
        "n",
        "mean",
        "sd",
        "RMS",
        "stop hits",
        "unit",
    ]);
    for s in &summary {
        let mut condition = Vec::new();
        if let Some(f) = s.leg_hz {
            condition.push(format!("{f} Hz"));
        }
        if let Some(c) = s.command_deg {
            condition.push(format!("{c}°"));
        }
        if !s.method.is_empty() {
            condition.push(s.method.clone());
        }
        let turns = s.kind == "closed-loop-battery";
        t.row(vec![
            s.protocol.clone(),
            condition.join(", "),
            s.n.to_string(),
            format!("{:.3}", s.mean),
            format!("{:.3}", s.sd),
            if turns {
                format!("{:.2}", s.rms)
            } else {
                String::new()
            },
            if turns {
                s.stop_hits.to_string()
            } else {
                String::new()
            },
            if s.unit.is_empty() {
                "mu".into()
            } else {
                s.unit.clone()
            },
        ]);
    }
    if !summary.is_empty() {
        print!("{}", t.render());
    }
    Ok(())
}

/// A warning for each serial port of `station` this machine does not have:
/// not an error, so a lab's station can be checked on a laptop.
fn warn_absent_ports(station: &Station) {
    use rig_campaign::station::{DynoLocation, RobotLocation};
    let mut ports = Vec::new();
    if let Some(RobotLocation::Serial(p)) = station.robot.as_ref().map(|r| &r.location) {
        ports.push(("robot.port", p.port.clone()));
    }
    if let Some(DynoLocation::Serial(p)) = station.dynamometer.as_ref().map(|d| &d.location) {
        ports.push(("dynamometer.port", p.port.clone()));
    }
    for (key, port) in ports {
        if !std::path::Path::new(&port).exists() {
            eprintln!(
                "warning: {}: {key} = {port:?} is not on this machine (plug it in before rig run; ls /dev/ttyUSB* /dev/ttyACM* lists ports)",
                station.source.display()
            );
        }
    }
}

/// Validate a campaign or station file without running it.
pub fn check(args: CheckArgs) -> Result<ExitCode> {
    // Read as every fixture is (a regular file, capped in size), and told
    // apart by what it holds, not by how a line looks.
    let text = rig_campaign::fixtures::read(&args.file)?;
    let is_station = text.parse::<toml::Table>().is_ok_and(|t| {
        !t.contains_key("protocol") && (t.contains_key("robot") || t.contains_key("dynamometer"))
    });
    if is_station {
        let station = load_station(&args.file)?;
        warn_absent_ports(&station);
        println!(
            "{}: station {} is valid ({}{})",
            args.file.display(),
            station.name,
            if station.all_emulated() {
                "emulated"
            } else {
                "hardware"
            },
            match (&station.robot, &station.dynamometer) {
                (Some(_), Some(_)) => ", robot and dynamometer",
                (Some(_), None) => ", robot",
                _ => ", dynamometer",
            }
        );
    } else {
        let campaign = load_campaign(&args.file)?;
        rig_campaign::limits::Judge::refuse(&rig_report::limits::LabJudge, &campaign)
            .map_err(anyhow::Error::msg)?;
        if let Some(station) = campaign.load_named_station() {
            let station = station.map_err(anyhow::Error::msg)?;
            warn_absent_ports(&station);
            campaign
                .check_station(&station)
                .map_err(anyhow::Error::msg)?;
        }
        let steps: usize = campaign.protocols.iter().map(|p| p.spec.steps()).sum();
        println!(
            "{}: campaign {} is valid: {}, {steps} trials or points",
            args.file.display(),
            campaign.name,
            crate::table::count(campaign.protocols.len(), "protocol")
        );
    }
    Ok(ExitCode::SUCCESS)
}
