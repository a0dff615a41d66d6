//! The inputs a run keeps: the campaign, the station, and every fixture the
//! station reads (robot, its motor, the telemetry layout, the dynamometer's
//! motor), and the claims the report judges against, copied into the run
//! directory when it starts, with the paths between them rewritten to point
//! at the copies, and each copy's SHA-256 in the start document. A resume or
//! a report loads these copies, not whatever the clone holds now, so a run
//! directory works from anywhere and when copied elsewhere.

use super::event::InputFile;
use super::sha256_hex;
use crate::fixtures::read;
use crate::plan::Campaign;
use crate::station::{DynoLocation, LayoutSource, Station};
use std::path::Path;

/// The campaign's copy.
pub const CAMPAIGN: &str = "campaign.toml";
/// The station's copy (its file paths point into `fixtures/`).
pub const STATION: &str = "station.toml";
/// The claims' copy.
pub const CLAIMS: &str = "claims.toml";
const ROBOT: &str = "fixtures/robot.toml";
const ROBOT_MOTOR: &str = "fixtures/robot-motor.toml";
const LAYOUT: &str = "fixtures/layout.toml";
const DYNO_MOTOR: &str = "fixtures/dyno-motor.toml";

/// The copies to write and what the start document says of them.
pub struct Snapshot {
    /// For the start document.
    pub inputs: Vec<InputFile>,
    /// `(file relative to the run, bytes)`.
    pub files: Vec<(String, Vec<u8>)>,
}

fn absolute(path: &Path) -> String {
    std::path::absolute(path)
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
}

/// Set `key` of `table` in TOML `text` to the string `value`, keeping the
/// rest of the text (comments included) as it is.
fn set_path(text: &str, table: Option<&str>, key: &str, value: &str) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let target = match table {
        None => doc.as_table_mut(),
        Some(t) => doc[t]
            .as_table_mut()
            .ok_or_else(|| format!("[{t}] is not a table"))?,
    };
    target[key] = toml_edit::value(value);
    Ok(doc.to_string())
}

/// The copies of everything `campaign` on `station` reads, and `claims`
/// (the claims file's text) when given.
pub fn snapshot(
    campaign: &Campaign,
    station: &Station,
    claims: Option<&str>,
) -> Result<Snapshot, String> {
    let mut snap = Snapshot {
        inputs: Vec::new(),
        files: Vec::new(),
    };
    let mut add = |role: &str, source: String, source_text: &str, file: &str, copy: String| {
        snap.inputs.push(InputFile {
            role: role.into(),
            source,
            file: file.into(),
            sha256: sha256_hex(copy.as_bytes()),
            source_sha256: sha256_hex(source_text.as_bytes()),
        });
        snap.files.push((file.into(), copy.into_bytes()));
    };
    let read_text = |path: &Path| read(path).map_err(|e| e.to_string());
    add(
        "campaign",
        absolute(&campaign.source),
        &campaign.text,
        CAMPAIGN,
        campaign.text.clone(),
    );
    let mut station_copy = station.text.clone();
    if let Some(role) = &station.robot {
        let robot_text = read_text(&role.robot.source)?;
        let motor_text = read_text(&role.robot.motor.source)?;
        let robot_copy = set_path(&robot_text, None, "motor", "robot-motor.toml")
            .map_err(|e| format!("{}: {e}", role.robot.source.display()))?;
        add(
            "robot",
            absolute(&role.robot.source),
            &robot_text,
            ROBOT,
            robot_copy,
        );
        add(
            "robot_motor",
            absolute(&role.robot.motor.source),
            &motor_text,
            ROBOT_MOTOR,
            motor_text.clone(),
        );
        let (source, layout_text) = match &role.layout_source {
            LayoutSource::Builtin(name) => (
                format!("built-in layout {name}"),
                rig_wire::Layout::builtin_text(name)
                    .ok_or_else(|| format!("no built-in layout {name}"))?
                    .to_string(),
            ),
            LayoutSource::File(path) => (absolute(path), read_text(path)?),
        };
        add("layout", source, &layout_text, LAYOUT, layout_text.clone());
        station_copy = set_path(&station_copy, Some("robot"), "robot", ROBOT)?;
        station_copy = set_path(&station_copy, Some("robot"), "layout", LAYOUT)?;
    }
    if let Some(DynoLocation::Emulated { motor, .. }) =
        station.dynamometer.as_ref().map(|d| &d.location)
    {
        let text = read_text(&motor.source)?;
        add(
            "dyno_motor",
            absolute(&motor.source),
            &text,
            DYNO_MOTOR,
            text.clone(),
        );
        station_copy = set_path(&station_copy, Some("dynamometer"), "motor", DYNO_MOTOR)?;
    }
    add(
        "station",
        absolute(&station.source),
        &station.text,
        STATION,
        station_copy,
    );
    if let Some(claims) = claims {
        add(
            "claims",
            "the claims built into this rig (fixtures/paper.toml)".into(),
            claims,
            CLAIMS,
            claims.to_string(),
        );
    }
    Ok(snap)
}

/// Check every kept input against its hash; the message names each file
/// that is missing or changed.
pub fn verify(dir: &Path, inputs: &[InputFile]) -> Result<(), String> {
    let mut wrong = Vec::new();
    for input in inputs {
        let path = dir.join(&input.file);
        match std::fs::read(&path) {
            Err(e) => wrong.push(format!("{} cannot be read ({e})", path.display())),
            Ok(bytes) => {
                let now = sha256_hex(&bytes);
                if now != input.sha256 {
                    wrong.push(format!(
                        "{} has changed since the run started (SHA-256 {} recorded, {} now)",
                        path.display(),
                        &input.sha256[..12],
                        &now[..12]
                    ));
                }
            }
        }
    }
    if wrong.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{}; a run goes on only with what it planned: put the files back as they were, or start a new run",
            wrong.join("; ")
        ))
    }
}

/// Sources edited since the run started (the run keeps to its copies, so
/// this is a note, not a refusal).
pub fn sources_changed(inputs: &[InputFile]) -> Vec<String> {
    inputs
        .iter()
        .filter(|i| Path::new(&i.source).is_absolute())
        .filter_map(|i| {
            let bytes = std::fs::read(&i.source).ok()?;
            (sha256_hex(&bytes) != i.source_sha256).then(|| {
                format!(
                    "{} has changed since the run started; the run goes on with its own copy, {}",
                    i.source, i.file
                )
            })
        })
        .collect()
}

/// The kept claims text, when the run has one and it is as recorded.
pub fn claims_text(dir: &Path, inputs: &[InputFile]) -> Option<String> {
    let input = inputs.iter().find(|i| i.role == "claims")?;
    let text = std::fs::read_to_string(dir.join(&input.file)).ok()?;
    (sha256_hex(text.as_bytes()) == input.sha256).then_some(text)
}
