//! The sweep file: a campaign, the station it runs on (emulated, in virtual
//! time), the seeds, and a grid of robot parameters, each axis a dotted key
//! of the station's robot file with the values it takes. Parsed in two
//! stages like every rig file: raw serde types, then checks that name the
//! file, line and key and say what would be valid. Nothing runs before the
//! whole sweep, every value of every axis included, has been checked.
//!
//! ```toml
//! name = "tail-design"
//! campaign = "../protocols/paper.toml"   # relative to this file
//! station = "../fixtures/stations/emulated.toml"   # default: the campaign's
//! seeds = { first = 1, last = 5 }        # or a list: seeds = [1, 2, 3]
//!
//! [[axis]]
//! key = "tail.end_mass_g"
//! values = [2, 3, 4, 5, 6, 7]
//! ```

use rig_campaign::fixtures::{Checker, FixtureError, parse, read, relative_to};
use rig_campaign::station::{RobotLocation, Station};
use rig_campaign::{Campaign, load_campaign, load_station};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Most seeds a sweep may give.
pub const MAX_SEEDS: usize = 1000;
/// Most cells (design points × seeds) a sweep may have.
pub const MAX_CELLS: usize = 100_000;
/// Most values one axis may take.
pub const MAX_VALUES: usize = 1000;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Spanned<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    campaign: Spanned<String>,
    station: Option<Spanned<String>>,
    seeds: Spanned<RawSeeds>,
    #[serde(default)]
    axis: Vec<RawAxis>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawSeeds {
    List(Vec<u64>),
    Range { first: u64, last: u64 },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    key: Spanned<String>,
    values: Spanned<Vec<f64>>,
}

/// One axis of the grid: a robot-file key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted key of the robot file (`tail.end_mass_g`).
    pub key: String,
    /// The values it takes, in the file's order.
    pub values: Vec<f64>,
}

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Its name (names its folder).
    pub name: String,
    /// The file it came from.
    pub source: PathBuf,
    /// The file's text (kept with the sweep's results).
    pub text: String,
    /// The campaign every cell runs.
    pub campaign: Campaign,
    /// The station, as its file gives it.
    pub station: Station,
    /// The station's file.
    pub station_file: PathBuf,
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// The grid's axes, the first the outermost.
    pub axes: Vec<Axis>,
}

impl Sweep {
    /// Design points: the grid's size (1 with no axis).
    pub fn points(&self) -> usize {
        // At most MAX_CELLS: the file's check bounds it.
        self.axes
            .iter()
            .fold(1usize, |n, a| n.saturating_mul(a.values.len()))
    }

    /// Cells: design points × seeds.
    pub fn cell_count(&self) -> usize {
        self.points() * self.seeds.len()
    }

    /// The sweep's size in words, stated before anything runs.
    pub fn describe(&self) -> String {
        let steps: usize = self.campaign.protocols.iter().map(|p| p.spec.steps()).sum();
        let grid = if self.axes.is_empty() {
            "no parameter grid".to_string()
        } else {
            self.axes
                .iter()
                .map(|a| format!("{} ({} values)", a.key, a.values.len()))
                .collect::<Vec<_>>()
                .join(" × ")
        };
        format!(
            "sweep {}: {} design points ({grid}) × {} seeds = {} runs of campaign {} ({} steps each, {} in all) on station {}",
            self.name,
            self.points(),
            self.seeds.len(),
            self.cell_count(),
            self.campaign.name,
            steps,
            steps * self.cell_count(),
            self.station.name
        )
    }
}

/// Read and check a sweep file and everything it names.
pub fn load_sweep(path: &Path) -> Result<Sweep, FixtureError> {
    let text = read(path)?;
    parse_sweep(path, &text)
}

/// Parse and check a sweep from `text`; `path` names it and anchors the
/// relative paths inside it.
pub fn parse_sweep(path: &Path, text: &str) -> Result<Sweep, FixtureError> {
    let raw: RawSweep = parse(path, text)?;
    let check = Checker { path, text };
    if let Some(problem) = rig_campaign::plan::name_problem(raw.name.get_ref()) {
        return Err(check.invalid(
            raw.name.span(),
            format!(
                "name = {:?} {problem}: give letters, digits, '-', '_' or '.' (not first) (it names the sweep's folder)",
                rig_campaign::plan::shown(raw.name.get_ref())
            ),
        ));
    }
    let campaign_file = relative_to(path, Path::new(raw.campaign.get_ref()));
    let campaign = load_campaign(&campaign_file)?;
    let station_file = match (&raw.station, &campaign.station) {
        (Some(s), _) => relative_to(path, Path::new(s.get_ref())),
        (None, Some(own)) => own.clone(),
        (None, None) => rig_campaign::station::default_station(&campaign_file),
    };
    let station = load_station(&station_file)?;
    let at_station = raw
        .station
        .as_ref()
        .map_or(raw.campaign.span(), |s| s.span());
    if !station.virtual_time() || station.operator.person {
        return Err(check.invalid(
            at_station,
            format!(
                "station {} is not emulated in virtual time with the twin as operator: a sweep runs the campaign many times, so every device must be emulated",
                station_file.display()
            ),
        ));
    }
    let robot = station
        .robot
        .as_ref()
        .filter(|r| matches!(r.location, RobotLocation::Emulated { .. }))
        .map(|r| r.robot.clone());
    if robot.is_none() && !raw.axis.is_empty() {
        return Err(check.invalid(
            at_station,
            format!(
                "station {} has no emulated robot, whose file the axes would change",
                station_file.display()
            ),
        ));
    }
    let seeds = match raw.seeds.get_ref() {
        RawSeeds::List(list) => list.clone(),
        RawSeeds::Range { first, last } if first <= last && last - first < MAX_SEEDS as u64 => {
            (*first..=*last).collect()
        }
        RawSeeds::Range { first, last } => {
            return Err(check.invalid(
                raw.seeds.span(),
                format!(
                    "seeds = {{ first = {first}, last = {last} }}: give first <= last, at most {MAX_SEEDS} seeds"
                ),
            ));
        }
    };
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if seeds.is_empty() || seeds.len() > MAX_SEEDS || sorted.len() != seeds.len() {
        return Err(check.invalid(
            raw.seeds.span(),
            format!(
                "seeds: give 1 to {MAX_SEEDS} distinct seeds (a list, or {{ first = 1, last = 20 }})"
            ),
        ));
    }
    // The size first, before any value is checked against the robot file:
    // a grid too big to run is refused at once, and never overflows.
    let cells = raw.axis.iter().try_fold(seeds.len(), |n, a| {
        n.checked_mul(a.values.get_ref().len())
            .filter(|&n| n <= MAX_CELLS)
    });
    if cells.is_none() {
        return Err(check.invalid(
            raw.seeds.span(),
            format!(
                "the grid's values × the seeds make more than {MAX_CELLS} cells: fewer values or seeds"
            ),
        ));
    }
    let mut axes: Vec<Axis> = Vec::new();
    // Axes need the robot (checked above); its file is read once.
    if let Some(robot) = &robot {
        let robot_text = read(&robot.source)?;
        for raw_axis in &raw.axis {
            let key = raw_axis.key.get_ref().clone();
            if axes.iter().any(|a| a.key == key) {
                return Err(check.invalid(
                    raw_axis.key.span(),
                    format!("axis key {key:?} is given twice: give each key one axis"),
                ));
            }
            let values = raw_axis.values.get_ref().clone();
            if values.is_empty()
                || values.len() > MAX_VALUES
                || values.iter().any(|v| !v.is_finite())
            {
                return Err(check.invalid(
                    raw_axis.values.span(),
                    format!("axis {key}: give 1 to {MAX_VALUES} finite values"),
                ));
            }
            // Each value alone must make a valid robot file: a key that is
            // not in the file, or a value the file's own checks refuse, is
            // found here, before anything runs.
            for v in &values {
                let changed = rig_analysis::calibrate::set_value(&robot_text, &key, *v)
                    .map_err(|e| {
                        check.invalid(
                            raw_axis.key.span(),
                            format!(
                                "axis key {e} in the robot file {} (give a dotted key of a number there, e.g. tail.end_mass_g)",
                                robot.source.display()
                            ),
                        )
                    })?;
                rig_campaign::fixtures::parse_robot(&robot.source, &changed, None).map_err(
                    |e| {
                        check.invalid(
                            raw_axis.values.span(),
                            format!("axis {key} = {v}: the robot file refuses it: {e}"),
                        )
                    },
                )?;
            }
            axes.push(Axis { key, values });
        }
    }
    let sweep = Sweep {
        name: raw.name.into_inner(),
        source: path.to_path_buf(),
        text: text.to_string(),
        campaign,
        station,
        station_file,
        seeds,
        axes,
    };
    Ok(sweep)
}
