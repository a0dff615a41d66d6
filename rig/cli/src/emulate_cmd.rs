//! `rig emulate robot --pty`: serve the firmware twin on a fresh
//! pseudo-terminal until interrupted, so any XBee client (rig's own driver,
//! a lab's Python scripts, a terminal) can talk to it as to the real radio.
//! The PTY's path goes alone on the first line of standard output; what is
//! being served goes to standard error.

use crate::signals::shutdown_signal;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use rig_campaign::fixtures::{load_layout, load_robot};
use rig_emulator::{
    ClientEvents, Clients, DynoFaults, DynoTwin, DynoTwinConfig, Environment, FaultConfig,
    RadioIdentity, RobotTwin, ServeOptions, TwinConfig, serve_dyno, serve_robot_to_clients,
};
use rig_wire::ApiMode;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Emulated devices.
#[derive(Debug, Subcommand)]
pub enum EmulateCommand {
    /// The imageproc firmware twin of the robot behind its XBee radio.
    Robot(RobotArgs),
    /// The dynamometer twin (the tail motor on a DSP6001-style bench).
    Dyno(DynoArgs),
}

/// Options of `rig emulate dyno`.
#[derive(Debug, Args)]
pub struct DynoArgs {
    /// Serve on a new pseudo-terminal and print its path.
    #[arg(long, required = true)]
    pty: bool,
    /// Motor description file with an [electrical] section.
    #[arg(long, default_value = "fixtures/motors/didel-superslicks-7mm.toml")]
    motor: PathBuf,
    /// Seed of the reading noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The controller's set-point ramp rate, rpm/s.
    #[arg(long, default_value_t = 10_000.0)]
    ramp_rpm_s: f64,
    /// Flag an alarm this many milliseconds after start.
    #[arg(long)]
    alarm_after_ms: Option<u64>,
    /// Stop answering this many milliseconds after start.
    #[arg(long)]
    silent_after_ms: Option<u64>,
}

/// Options of `rig emulate robot`.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// Serve on a new pseudo-terminal and print its path.
    #[arg(long, required = true)]
    pty: bool,
    /// Robot description file (its physics).
    #[arg(long, default_value = "fixtures/robots/taylroach.toml")]
    robot: PathBuf,
    /// Telemetry layout: a built-in name or a descriptor file.
    #[arg(long, default_value = "taylroach-v1")]
    layout: String,
    /// The robot's 16-bit radio address (decimal or 0x hex).
    #[arg(long, default_value = "0x2052", value_parser = parse_address)]
    addr: u16,
    /// The host radio's own 16-bit address (what its `MY` reads).
    #[arg(long, default_value = "0x0001", value_parser = parse_address)]
    host_addr: u16,
    /// The robot radio's node identifier (`NI`, at most 20 characters).
    #[arg(long, default_value = "TAYLROACH")]
    node_id: String,
    /// The host radio's node identifier (`NI`).
    #[arg(long, default_value = "RIG HOST")]
    host_node_id: String,
    /// The radios' channel (`CH`, 0x0B to 0x1A).
    #[arg(long, default_value = "0x0C", value_parser = parse_channel)]
    channel: u8,
    /// The radios' PAN id (`ID`).
    #[arg(long, default_value = "0x3332", value_parser = parse_address)]
    pan_id: u16,
    /// XBee API mode: 1 (plain) or 2 (escaped).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    api_mode: u8,
    /// Baud rate to pace output to, with --pace.
    #[arg(long, default_value_t = 57600)]
    baud: u32,
    /// Pace output to --baud as the real serial line would.
    #[arg(long)]
    pace: bool,
    /// Seed of every random draw (sensor noise, friction, faults).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fraction of frames to lose, each way (0 to 1).
    #[arg(long, default_value_t = 0.0)]
    drop: f64,
    /// Fraction of bytes to corrupt, each way (0 to 1).
    #[arg(long, default_value_t = 0.0)]
    corrupt: f64,
    /// Latency in the air: every frame from the robot arrives this many
    /// milliseconds later (throughput is unchanged).
    #[arg(long, default_value_t = 0)]
    delay_ms: u64,
    /// Fraction of frames, each way, whose length byte gets one bit flipped.
    #[arg(long, default_value_t = 0.0)]
    flip_length: f64,
    /// Append every recording the twin saves to this file, one JSON line of
    /// hex samples each: what it could send, to check read-back against.
    #[arg(long, value_name = "FILE")]
    sent_log: Option<PathBuf>,
    /// Reset the robot by itself this many milliseconds after start.
    #[arg(long)]
    reset_after_ms: Option<u64>,
    /// A robot that is off or out of range: the host's radio still answers,
    /// every TX request with status 1 (no ACK).
    #[arg(long)]
    silent: bool,
    /// Hold the robot off the ground (free fall experiments).
    #[arg(long)]
    airborne: bool,
    /// Record every byte on the PTY, both ways with times, to this new file
    /// (docs/capture-format.md).
    #[arg(long, value_name = "FILE")]
    capture: Option<PathBuf>,
}

/// Watch the PTY's path for clients opening and closing it (inotify): the
/// serve loop learns how many have it open, and the discard flushes what the
/// PTY holds for its reader, so a new client never reads the bytes meant for
/// one that left.
fn watch_clients(path: &str) -> std::io::Result<ClientEvents> {
    use nix::sys::inotify::{AddWatchFlags, InitFlags, Inotify};
    use nix::sys::termios;
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    // Our own handle on the client end, opened before the watch so that it
    // is not seen, for reading away what waits for a reader.
    let own = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(nix::libc::O_NONBLOCK | nix::libc::O_NOCTTY)
        .open(path)?;
    let inotify = Inotify::init(InitFlags::IN_CLOEXEC).map_err(std::io::Error::from)?;
    inotify
        .add_watch(path, AddWatchFlags::IN_OPEN | AddWatchFlags::IN_CLOSE)
        .map_err(std::io::Error::from)?;
    let (open, watcher) = tokio::sync::watch::channel(Clients::default());
    std::thread::spawn(move || {
        // Events are taken in order, not counted: inotify merges an event
        // into an identical one not yet read, so opens and closes need not
        // pair up. The last one says whether a client is there.
        let mut state = Clients::default();
        while let Ok(events) = inotify.read_events() {
            for e in events {
                if e.mask.contains(AddWatchFlags::IN_OPEN) {
                    state.present = true;
                } else if e.mask.intersects(AddWatchFlags::IN_CLOSE) {
                    state.present = false;
                    state.closes += 1;
                }
            }
            if open.send(state).is_err() {
                return;
            }
        }
    });
    Ok(ClientEvents {
        open: watcher,
        discard: Box::new(move || {
            // The line discipline holds 4 KiB and refills from the PTY's
            // buffers as it empties: read until it stays empty.
            let mut buf = [0u8; 4096];
            let mut quiet = 0;
            // A client that left may have put the line back in canonical
            // mode, where binary bytes wait for a newline: raw, to read.
            if let Ok(mut t) = termios::tcgetattr(&own) {
                termios::cfmakeraw(&mut t);
                let _ = termios::tcsetattr(&own, termios::SetArg::TCSANOW, &t);
            }
            while quiet < 3 {
                match (&own).read(&mut buf) {
                    Ok(n) if n > 0 => quiet = 0,
                    _ => {
                        quiet += 1;
                        std::thread::sleep(std::time::Duration::from_millis(2));
                    }
                }
            }
        }),
    })
}

/// Every 50 ms, append the twin's new recordings to `file`: one line each,
/// `{"samples":["hex",…]}`.
async fn write_sent_log(twin: rig_emulator::serve::SharedTwin, mut file: std::fs::File) {
    loop {
        tokio::time::sleep(Duration::from_millis(50)).await;
        let recordings = twin.lock().expect("twin lock").take_sent_log();
        for samples in recordings {
            let hex: Vec<String> = samples
                .iter()
                .map(|s| s.iter().map(|b| format!("{b:02x}")).collect())
                .collect();
            let line = serde_json::json!({ "samples": hex }).to_string();
            if writeln!(file, "{line}").is_err() {
                return;
            }
        }
    }
}

fn parse_address(s: &str) -> Result<u16, String> {
    let parsed = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u16::from_str_radix(hex, 16),
        None => s.parse(),
    };
    parsed.map_err(|_| format!("{s} is not a 16-bit address: give 0 to 65535, or 0x0000 to 0xFFFF"))
}

fn parse_channel(s: &str) -> Result<u8, String> {
    let parsed = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => s.parse(),
    };
    parsed.map_err(|_| format!("{s} is not a channel: give 0x0B to 0x1A (11 to 26)"))
}

/// Run an emulator.
pub fn run(cmd: EmulateCommand) -> Result<ExitCode> {
    match cmd {
        EmulateCommand::Robot(args) => robot(args),
        EmulateCommand::Dyno(args) => dyno(args),
    }
}

fn dyno(args: DynoArgs) -> Result<ExitCode> {
    if !(args.ramp_rpm_s.is_finite() && args.ramp_rpm_s > 0.0) {
        bail!(
            "--ramp-rpm-s {} is out of range: give a ramp rate above 0 rpm/s",
            args.ramp_rpm_s
        );
    }
    let motor = rig_campaign::load_motor(&args.motor).context("loading the motor")?;
    let Some(physics) = motor.electrical else {
        bail!(
            "{}: no [electrical] section: the dynamometer twin needs the motor's supply voltage, resistance, torque constant and current limit",
            args.motor.display()
        );
    };
    let mut config = DynoTwinConfig::new(physics);
    config.seed = args.seed;
    config.ramp_rpm_s = args.ramp_rpm_s;
    let faults = DynoFaults {
        alarm_after: args.alarm_after_ms.map(Duration::from_millis),
        silent_after: args.silent_after_ms.map(Duration::from_millis),
    };
    serve_on_pty(
        &format!("{} on a DSP6001 twin", motor.name),
        true,
        move |master, _| async move {
            serve_dyno(master, Arc::new(Mutex::new(DynoTwin::new(config))), faults).await
        },
    )
}

/// Open a PTY, print its path, serve on it until the serve ends or Ctrl-C.
/// With `hold_slave` the emulator keeps the client end open itself, so the
/// master never sees a client leave; without, the serve loop must take the
/// master's EIO as "no client" (and drops what was on its way to the last).
fn serve_on_pty<F, Fut>(what: &str, hold_slave: bool, serve: F) -> Result<ExitCode>
where
    F: FnOnce(tokio_serial::SerialStream, String) -> Fut,
    Fut: std::future::Future<Output = std::io::Result<()>>,
{
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async move {
        let pty = rig_devices::transport::pty_pair().context("opening a pseudo-terminal")?;
        println!("{}", pty.path);
        std::io::stdout().flush().ok();
        eprintln!("rig emulate: {what} on {}; Ctrl-C stops", pty.path);
        let _hold_open = hold_slave.then_some(pty.slave);
        tokio::select! {
            served = serve(pty.master, pty.path.clone()) => served.context("serving the pseudo-terminal")?,
            _ = shutdown_signal() => eprintln!("rig emulate: stopped"),
        }
        Ok(ExitCode::SUCCESS)
    })
}

fn robot(args: RobotArgs) -> Result<ExitCode> {
    let faults = FaultConfig {
        drop_frames: args.drop,
        corrupt_bytes: args.corrupt,
        reply_delay: Duration::from_millis(args.delay_ms),
        reset_after: args.reset_after_ms.map(Duration::from_millis),
        silent: args.silent,
        flip_length: args.flip_length,
    };
    if let Err(e) = faults.validate() {
        bail!(
            "--{}",
            e.replace("drop_frames", "drop")
                .replace("corrupt_bytes", "corrupt")
                .replace("flip_length", "flip-length")
        );
    }
    if !rig_devices::transport::COMMON_BAUDS.contains(&args.baud) {
        bail!(
            "--baud {} is not a rate the radios use: give one of {:?}",
            args.baud,
            rig_devices::transport::COMMON_BAUDS
        );
    }
    let robot = load_robot(&args.robot, None).context("loading the robot")?;
    let layout = load_layout(&args.layout).context("loading the telemetry layout")?;
    let mut config = TwinConfig::new(robot.params, robot.twin, layout);
    config.address = args.addr;
    config.seed = args.seed;
    let mut twin = RobotTwin::new(config);
    twin.set_environment(Environment {
        airborne: args.airborne,
        ..Environment::default()
    });
    let identity = RadioIdentity {
        host_address: args.host_addr,
        host_node_id: args.host_node_id.clone(),
        robot_node_id: args.node_id.clone(),
        channel: args.channel,
        pan_id: args.pan_id,
    };
    if let Err(e) = identity.validate(args.addr) {
        bail!("the radios' identity (--host-addr, --node-id, --host-node-id, --channel): {e}");
    }
    let options = ServeOptions {
        api_mode: ApiMode::from_number(args.api_mode).expect("clap checked 1..=2"),
        identity,
        pace_baud: args.pace.then_some(args.baud),
        faults,
        fault_seed: None,
        line_baud: args.baud,
        every_tick: false,
    };
    let what = format!(
        "{} at address 0x{:04X} (API mode {}, {} baud{}, seed {})",
        robot.name,
        args.addr,
        args.api_mode,
        args.baud,
        if args.pace { ", paced" } else { ", unpaced" },
        args.seed
    );
    let capture = match &args.capture {
        None => None,
        Some(path) => {
            let header = rig_devices::capture::CaptureHeader::robot(
                "emulator",
                args.baud,
                args.api_mode,
                args.addr,
                rig_campaign::store::utc_iso(std::time::SystemTime::now()),
            );
            Some(
                rig_devices::capture::CaptureWriter::create(path, &header)
                    .with_context(|| format!("creating the capture {}", path.display()))?,
            )
        }
    };
    let sent_log = match &args.sent_log {
        None => None,
        Some(path) => {
            twin.keep_sent_log();
            Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .with_context(|| format!("opening the sent log {}", path.display()))?,
            )
        }
    };
    serve_on_pty(&what, true, move |master, path| async move {
        let twin = rig_emulator::SharedTwin::new(twin);
        if let Some(file) = sent_log {
            tokio::spawn(write_sent_log(twin.clone(), file));
        }
        // Without inotify the twin still serves; only a client that left
        // may leave bytes for the next.
        let clients = watch_clients(&path)
            .map_err(|e| {
                eprintln!(
                    "rig emulate: cannot watch {path} for clients ({e}): output meant for a client that closed it may reach the next"
                )
            })
            .ok();
        match capture {
            Some(writer) => {
                let tapped = rig_devices::capture::Tap::device(master, writer);
                serve_robot_to_clients(tapped, twin, options, clients).await
            }
            None => serve_robot_to_clients(master, twin, options, clients).await,
        }
    })
}
