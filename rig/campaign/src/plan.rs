//! Campaign files (`protocols/*.toml`): a name, the station to run on by
//! default, a seed, and a list of `[[protocol]]` tables, each with a `kind`
//! and that kind's parameters. Stage one reads the header and each
//! protocol's kind; stage two deserializes each protocol into its kind's own
//! schema (unknown keys denied, spans kept) and validates it.

use crate::fixtures::{Checker, FixtureError, parse, read, relative_to};
use crate::limits::{
    ClaimLimit, Limit, RawClaimLimit, RawLimit, validate_claim_limits, validate_limits,
};
use crate::location::{LineColumn, describe_toml_error};
use crate::protocols::batteries::{Battery, BatteryKind, RawBattery};
use crate::protocols::dyno_sweep::{DynoSweep, RawDynoSweep};
use crate::protocols::slope::{RawSlope, SlopeFriction};
use serde::Deserialize;
use serde::de::IgnoredAny;
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The protocol kinds a campaign may list.
pub const KINDS: &[&str] = &[
    "dyno-sweep",
    "slope-friction",
    "open-loop-battery",
    "closed-loop-battery",
    "free-fall",
    "tail-step",
    "turn-path",
];

/// A validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Its name (used in the run directory's name).
    pub name: String,
    /// The file it came from.
    pub source: PathBuf,
    /// The file's text, kept for the run store.
    pub text: String,
    /// The station it names, resolved against the file.
    pub station: Option<PathBuf>,
    /// Where in the file it names it.
    pub station_at: Option<LineColumn>,
    /// Seed of everything random on an emulated station.
    pub seed: u64,
    /// The protocols, in order.
    pub protocols: Vec<Protocol>,
    /// Its `[[limit]]` tables on the report's claims.
    pub claim_limits: Vec<ClaimLimit>,
}

/// One protocol of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// Its name, unique in the campaign (a folder of the run).
    pub name: String,
    /// What it does.
    pub spec: ProtocolSpec,
    /// Its `[[protocol.limit]]` tables (and `max_rms_error_deg`, which is
    /// one).
    pub limits: Vec<Limit>,
}

/// A protocol's kind and parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum ProtocolSpec {
    /// A dynamometer torque–speed sweep.
    DynoSweep(DynoSweep),
    /// Friction by slope balance at each leg frequency.
    Slope(SlopeFriction),
    /// A battery of robot trials.
    Battery(Battery),
}

impl ProtocolSpec {
    /// The kind's name as campaign files write it.
    pub fn kind(&self) -> &'static str {
        match self {
            ProtocolSpec::DynoSweep(_) => "dyno-sweep",
            ProtocolSpec::Slope(_) => "slope-friction",
            ProtocolSpec::Battery(b) => b.kind.name(),
        }
    }

    /// Steps the protocol runs (points, trials), for progress.
    pub fn steps(&self) -> usize {
        match self {
            ProtocolSpec::DynoSweep(s) => s.points().len(),
            ProtocolSpec::Slope(s) => s.trials().len(),
            ProtocolSpec::Battery(b) => b.trials.len(),
        }
    }

    /// Whether it needs the robot.
    pub fn needs_robot(&self) -> bool {
        !matches!(self, ProtocolSpec::DynoSweep(_))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHead {
    name: Spanned<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    station: Option<Spanned<String>>,
    seed: Option<u64>,
    /// Read in stage two, kind by kind; here only accepted.
    #[serde(default)]
    #[allow(dead_code)]
    protocol: Vec<IgnoredAny>,
    /// Limits on the report's claims.
    #[serde(default)]
    limit: Vec<RawClaimLimit>,
}

/// A protocol's `limit` array, read apart from its kind's parameters.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProtocolLimits {
    #[serde(default)]
    limit: Vec<RawLimit>,
}

/// Deserialize one `[[protocol]]` table into `T`, keeping its spans.
pub fn protocol_table<T: for<'de> Deserialize<'de>>(
    path: &Path,
    text: &str,
    table: Spanned<DeTable<'_>>,
) -> Result<T, FixtureError> {
    T::deserialize(toml::de::Deserializer::from(table)).map_err(|e| {
        let (at, message) = describe_toml_error(text, &e);
        FixtureError::Invalid {
            path: path.to_path_buf(),
            at,
            message,
        }
    })
}

impl Campaign {
    /// Load the station the campaign names; an error is told at the
    /// campaign's `station` key as well as in the station's own words.
    pub fn load_named_station(&self) -> Option<Result<crate::station::Station, String>> {
        let path = self.station.as_ref()?;
        Some(crate::station::load_station(path).map_err(|e| {
            format!(
                "{}:{}: station = {:?}: {e}",
                self.source.display(),
                self.station_at.unwrap_or(LineColumn { line: 1, column: 1 }),
                path.display().to_string()
            )
        }))
    }

    /// Whether `station` has every device the protocols need; the error
    /// names the protocol, the device and the station.
    pub fn check_station(&self, station: &crate::station::Station) -> Result<(), String> {
        for p in &self.protocols {
            let (role, missing) = if p.spec.needs_robot() {
                ("robot", station.robot.is_none())
            } else {
                ("dynamometer", station.dynamometer.is_none())
            };
            if missing {
                return Err(format!(
                    "protocol {} needs a {role} but station {} ({}) has no [{role}]",
                    p.name,
                    station.name,
                    station.source.display()
                ));
            }
        }
        Ok(())
    }
}

/// At most the first 80 characters of a value from a file, for a message:
/// a huge value is never echoed whole.
pub fn shown(text: &str) -> String {
    match text.char_indices().nth(80) {
        Some((i, _)) => format!("{}…", &text[..i]),
        None => text.to_string(),
    }
}

/// The files and folders of a run directory besides the protocols' own
/// folders (see docs/run-directory.md).
pub const RUN_ENTRIES: &[&str] = &[
    "journal.jsonl",
    "run.lock",
    "campaign.toml",
    "station.toml",
    "claims.toml",
    "results.csv",
    "report.md",
    "report.html",
    "data-dictionary.csv",
    "fixtures",
    "figures",
    "tables",
];

/// The most protocols one campaign may list.
pub const MAX_PROTOCOLS: usize = 64;

/// The most trials and sweep points one campaign may plan in all.
pub const MAX_CAMPAIGN_STEPS: usize = 20_000;

/// The longest campaign or protocol name: it becomes a folder name, and
/// file systems cap those at 255 bytes with the run's stamp added.
pub const MAX_NAME_LEN: usize = 64;

/// Why `name` cannot name a folder of a run, if it cannot: names are
/// letters, digits, `-`, `_` and `.`, not starting with `.`, at most
/// [`MAX_NAME_LEN`] long, so no name can climb out of the run directory,
/// hide, or carry a separator or a control character.
pub fn name_problem(name: &str) -> Option<String> {
    if name.is_empty() {
        return Some("is empty".into());
    }
    if name.len() > MAX_NAME_LEN {
        return Some(format!(
            "is {} characters long (at most {MAX_NAME_LEN})",
            name.len()
        ));
    }
    if name.starts_with('.') {
        return Some("starts with '.'".into());
    }
    name.chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
        .map(|c| format!("holds {c:?}"))
}

/// Parse and validate a campaign from `text`; `path` names it and anchors
/// the relative paths inside it.
pub fn parse_campaign(path: &Path, text: &str) -> Result<Campaign, FixtureError> {
    let head: RawHead = parse(path, text)?;
    let check = Checker { path, text };
    let name = head.name.get_ref().to_string();
    if let Some(problem) = name_problem(&name) {
        return Err(check.invalid(
            head.name.span(),
            format!(
                "name = {:?} {problem}: give letters, digits, '-', '_' or '.' (not first), at most {MAX_NAME_LEN} (it names the run's folder)",
                shown(&name)
            ),
        ));
    }
    let doc = DeTable::parse(text).map_err(|e| {
        let (at, message) = describe_toml_error(text, &e);
        FixtureError::Invalid {
            path: path.to_path_buf(),
            at,
            message,
        }
    })?;
    let items: Vec<Spanned<DeTable>> = match doc
        .get_ref()
        .get("protocol")
        .map(|v| (v.span(), v.get_ref()))
    {
        Some((_, DeValue::Array(items))) => items
            .iter()
            .filter_map(|item| match item.get_ref() {
                DeValue::Table(t) => Some(Spanned::new(item.span(), t.clone())),
                _ => None,
            })
            .collect(),
        _ => Vec::new(),
    };
    if items.is_empty() {
        return Err(FixtureError::Invalid {
            path: path.to_path_buf(),
            at: LineColumn { line: 1, column: 1 },
            message: format!(
                "the campaign lists no protocols: add a [[protocol]] table with kind = one of {}",
                KINDS.join(", ")
            ),
        });
    }
    if items.len() > MAX_PROTOCOLS {
        return Err(FixtureError::Invalid {
            path: path.to_path_buf(),
            at: LineColumn { line: 1, column: 1 },
            message: format!(
                "the campaign lists {} protocols: at most {MAX_PROTOCOLS} (split it into several campaigns)",
                items.len()
            ),
        });
    }
    let mut protocols: Vec<Protocol> = Vec::new();
    let mut planned = 0usize;
    for (i, mut item) in items.into_iter().enumerate() {
        let at = item.span();
        // Limits are read apart: every kind takes them, and they are checked
        // against the protocol the kind's parameters plan.
        let raw_limits: Vec<RawLimit> = match item.get_mut().remove("limit") {
            Some(value) => {
                let mut table = DeTable::new();
                table.insert(Spanned::new(value.span(), "limit".into()), value);
                let raw: RawProtocolLimits =
                    protocol_table(path, text, Spanned::new(at.clone(), table))?;
                raw.limit
            }
            None => Vec::new(),
        };
        let item_name_span = item.get_ref().get("name").map(|n| n.span());
        let kind = match item.get_ref().get("kind").map(|k| (k.span(), k.get_ref())) {
            Some((_, DeValue::String(s))) => s.to_string(),
            Some((span, _)) => {
                return Err(check.invalid(
                    span,
                    format!(
                        "protocol[{i}].kind must be a string: give one of {}",
                        KINDS.join(", ")
                    ),
                ));
            }
            None => {
                return Err(check.invalid(
                    at,
                    format!(
                        "protocol[{i}].kind is missing: give one of {}",
                        KINDS.join(", ")
                    ),
                ));
            }
        };
        let protocol = match kind.as_str() {
            "dyno-sweep" => {
                let raw: RawDynoSweep = protocol_table(path, text, item)?;
                let sweep = DynoSweep::validate(&check, i, raw)?;
                Protocol {
                    name: sweep.name.clone(),
                    spec: ProtocolSpec::DynoSweep(sweep),
                    limits: Vec::new(),
                }
            }
            "slope-friction" => {
                let raw: RawSlope = protocol_table(path, text, item)?;
                let slope = SlopeFriction::validate(&check, i, raw)?;
                Protocol {
                    name: slope.name.clone(),
                    spec: ProtocolSpec::Slope(slope),
                    limits: Vec::new(),
                }
            }
            k if BatteryKind::from_name(k).is_some() => {
                let raw: RawBattery = protocol_table(path, text, item)?;
                let battery =
                    Battery::validate(&check, i, BatteryKind::from_name(k).expect("matched"), raw)?;
                Protocol {
                    name: battery.name.clone(),
                    spec: ProtocolSpec::Battery(battery),
                    limits: Vec::new(),
                }
            }
            other => {
                let kind_span = match item.get_ref().get("kind") {
                    Some(k) => k.span(),
                    None => at,
                };
                return Err(check.invalid(
                    kind_span,
                    format!(
                        "protocol[{i}].kind = {:?} is unknown: give one of {}",
                        shown(other),
                        KINDS.join(", ")
                    ),
                ));
            }
        };
        let mut protocol = protocol;
        protocol.limits = validate_limits(&check, i, &protocol.spec, raw_limits, at.clone())?;
        if let ProtocolSpec::Battery(b) = &protocol.spec
            && let Some(rms) = b.max_rms_error_deg
        {
            protocol.limits.push(crate::limits::max_rms_limit(
                rms,
                LineColumn::of_span(text, &at),
            ));
        }
        let name_at = item_name_span.unwrap_or(at.clone());
        if let Some(problem) = name_problem(&protocol.name) {
            return Err(check.invalid(
                name_at,
                format!(
                    "protocol[{i}].name = {:?} {problem}: give letters, digits, '-', '_' or '.' (not first), at most {MAX_NAME_LEN} (it names the protocol's folder in the run)",
                    shown(&protocol.name)
                ),
            ));
        }
        // A protocol's folder sits beside the run's own files: a name that
        // is one of them would fail the run when it writes there (after
        // every trial, for the report).
        if RUN_ENTRIES
            .iter()
            .any(|r| r.eq_ignore_ascii_case(&protocol.name))
            || protocol.name.to_ascii_lowercase().starts_with("journal.")
        {
            return Err(check.invalid(
                name_at,
                format!(
                    "protocol[{i}].name = {:?} is the name of one of the run directory's own files or folders ({}, journal.*): choose another",
                    protocol.name,
                    RUN_ENTRIES.join(", ")
                ),
            ));
        }
        // Case-blind, as some file systems are: "TS" and "ts" would share
        // a folder there.
        if protocols
            .iter()
            .any(|p| p.name.eq_ignore_ascii_case(&protocol.name))
        {
            return Err(check.invalid(
                name_at,
                format!(
                    "protocol[{i}].name = \"{}\" is used twice: names must be unique (ignoring case; protocols without a name are named by their kind)",
                    protocol.name
                ),
            ));
        }
        planned += protocol.spec.steps();
        if planned > MAX_CAMPAIGN_STEPS {
            return Err(check.invalid(
                at,
                format!(
                    "protocol[{i}] brings the campaign to {planned} trials and points: at most {MAX_CAMPAIGN_STEPS} in one campaign (split it)"
                ),
            ));
        }
        protocols.push(protocol);
    }
    Ok(Campaign {
        name,
        source: path.to_path_buf(),
        text: text.to_string(),
        station_at: head
            .station
            .as_ref()
            .map(|s| LineColumn::of_span(text, &s.span())),
        station: head
            .station
            .map(|s| relative_to(path, Path::new(s.get_ref()))),
        seed: head.seed.unwrap_or(1),
        protocols,
        claim_limits: validate_claim_limits(&check, head.limit)?,
    })
}

/// Read a campaign file.
pub fn load_campaign(path: &Path) -> Result<Campaign, FixtureError> {
    parse_campaign(path, &read(path)?)
}
