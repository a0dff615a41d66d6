//! Robot and motor description files (`fixtures/robots/*.toml`,
//! `fixtures/motors/*.toml`): the raw TOML schemas with units in their key
//! names, and their validation into the model's SI parameter types.
//!
//! Stage one is serde with unknown keys denied; stage two checks each value's
//! range. Every error names the file, line, column and key, and says what
//! would be valid.

use crate::location::LineColumn;
use rig_emulator::robot::{GroundModel, TwinPhysics};
use rig_model::{DcMotor, MotorCurve, RobotParams, TailParams};
use serde::Deserialize;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use toml::Spanned;

const RPM: f64 = 2.0 * PI / 60.0;
const DEG: f64 = PI / 180.0;

/// A description file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FixtureError {
    /// The file could not be read.
    #[error("{}: cannot read: {}{}", path.display(), reason(error), read_hint(error))]
    Read {
        /// The file.
        path: PathBuf,
        /// Why (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// The file was read but something in it is wrong.
    #[error("{}:{at}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Where in it.
        at: LineColumn,
        /// What is wrong, naming the key, and what would be valid.
        message: String,
    },
}

/// The reason without Rust's "(os error N)" suffix.
pub(crate) fn reason(error: &std::io::Error) -> String {
    let text = error.to_string();
    match text.find(" (os error") {
        Some(i) => text[..i].to_lowercase(),
        None => text.to_lowercase(),
    }
}

pub(crate) fn read_hint(error: &std::io::Error) -> &'static str {
    match error.kind() {
        std::io::ErrorKind::NotFound => {
            " (check the path; relative paths in a file are relative to that file)"
        }
        _ => "",
    }
}

/// A validated robot description.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The robot's name.
    pub name: String,
    /// Its physical parameters, SI.
    pub params: RobotParams,
    /// What its emulated twin is like beyond the model (the `[twin]` table;
    /// the defaults where the file has none).
    pub twin: TwinPhysics,
    /// The parameters the file declares unknown, for `rig calibrate`.
    pub unknowns: Vec<Unknown>,
    /// The motor it uses.
    pub motor: Motor,
    /// The file it came from.
    pub source: PathBuf,
}

/// A parameter of a robot file that calibration may fit: its dotted key in
/// the file and the range it must stay in, in the key's own unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// Dotted key, e.g. `drivetrain.efficiency`.
    pub key: String,
    /// Lowest and highest value allowed.
    pub bounds: [f64; 2],
    /// The file's current value.
    pub value: f64,
    /// Why it is unknown / what it stands for (the file's `why`).
    pub why: String,
}

/// A validated motor description.
#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    /// The motor's name.
    pub name: String,
    /// Its torque–speed curve at the shaft, SI.
    pub curve: MotorCurve,
    /// Its electrical constants and losses, when the file gives them (the
    /// dynamometer twin needs them).
    pub electrical: Option<DcMotor>,
    /// The file it came from.
    pub source: PathBuf,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    name: String,
    motor: Spanned<String>,
    body: RawBody,
    tail: RawTail,
    drivetrain: RawDrivetrain,
    twin: Option<RawTwin>,
    #[serde(default)]
    unknown: Vec<RawUnknown>,
    calibration: Option<toml::Table>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUnknown {
    key: Spanned<String>,
    bounds: Spanned<[f64; 2]>,
    why: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawTwin {
    command_lag_ms: Option<Spanned<f64>>,
    tail_deadzone: Option<Spanned<f64>>,
    gyro_noise_deg_s: Option<Spanned<f64>>,
    gyro_bias_deg_s: Option<Spanned<f64>>,
    battery_spread: Option<Spanned<f64>>,
    held_rate_deg_s: Option<Spanned<f64>>,
    leg_lag_s: Option<Spanned<f64>>,
    stride_cm: Option<Spanned<f64>>,
    ground: Option<RawGround>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawGround {
    mu_standing: Option<Spanned<f64>>,
    mu_running: Option<Spanned<f64>>,
    decay_hz: Option<Spanned<f64>>,
    trial_spread: Option<Spanned<f64>>,
    slip_per_cycle_mm: Option<Spanned<f64>>,
    flexure_stiffness_mNm_per_rad: Option<Spanned<f64>>,
    flexure_damping_mNm_s_per_rad: Option<Spanned<f64>>,
    gait_moment_noise_mNm: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBody {
    mass_g: Spanned<f64>,
    length_cm: Spanned<f64>,
    width_cm: Spanned<f64>,
    yaw_inertia_g_cm2: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTail {
    length_cm: Spanned<f64>,
    end_mass_g: Spanned<f64>,
    spar_mass_g: Spanned<f64>,
    range_deg: Spanned<[f64; 2]>,
    stop_restitution: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrivetrain {
    gear_ratio: Spanned<f64>,
    efficiency: Spanned<f64>,
    back_drivable: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotor {
    name: String,
    curve: RawCurve,
    electrical: Option<RawElectrical>,
    #[allow(dead_code)]
    fit: Option<RawFit>,
}

/// Provenance of a motor file written by a dynamometer fit.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case, dead_code)]
struct RawFit {
    source: Option<String>,
    device: Option<String>,
    fitted_utc: Option<String>,
    readings: Option<u64>,
    points: Option<u64>,
    residual_rms_mNm: Option<f64>,
    plateau_torque_ci95_mNm: Option<f64>,
    knee_speed_ci95_rpm: Option<f64>,
    no_load_speed_ci95_rpm: Option<f64>,
    ramp_rate_rpm_s: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawCurve {
    plateau_torque_mNm: Spanned<f64>,
    knee_speed_rpm: Spanned<f64>,
    no_load_speed_rpm: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawElectrical {
    supply_voltage_V: Spanned<f64>,
    winding_resistance_ohm: Spanned<f64>,
    torque_constant_mNm_per_A: Spanned<f64>,
    current_limit_A: Spanned<f64>,
    coulomb_friction_mNm: Option<Spanned<f64>>,
    viscous_friction_mNm_per_krpm: Option<Spanned<f64>>,
}

/// Checks values against their ranges, remembering the file for errors.
pub struct Checker<'a> {
    /// The file.
    pub path: &'a Path,
    /// Its text.
    pub text: &'a str,
}

impl Checker<'_> {
    /// An error at `span` of the file.
    pub fn invalid(&self, span: std::ops::Range<usize>, message: String) -> FixtureError {
        FixtureError::Invalid {
            path: self.path.to_path_buf(),
            at: LineColumn::of_span(self.text, &span),
            message,
        }
    }

    /// `value` must be finite and above `min` (or at least `min` when
    /// `inclusive`), and at most `max`.
    pub fn range(
        &self,
        key: &str,
        value: &Spanned<f64>,
        min: f64,
        inclusive: bool,
        max: f64,
    ) -> Result<f64, FixtureError> {
        let v = *value.get_ref();
        let above = if inclusive { v >= min } else { v > min };
        if v.is_finite() && above && v <= max {
            Ok(v)
        } else {
            let lower = if inclusive {
                "at least"
            } else {
                "greater than"
            };
            let upper = if max < f64::MAX {
                format!(" and at most {max}")
            } else {
                " (and finite)".to_string()
            };
            Err(self.invalid(
                value.span(),
                format!("{key} = {v} is out of range: must be {lower} {min}{upper}"),
            ))
        }
    }

    /// `value` must be a finite number above zero.
    pub fn positive(&self, key: &str, value: &Spanned<f64>) -> Result<f64, FixtureError> {
        self.range(key, value, 0.0, false, f64::MAX)
    }
}

/// Largest description file read, bytes: far above any real one, far below
/// what a device such as `/dev/zero` would pour in.
pub const MAX_FILE_BYTES: u64 = 512 << 10;

/// Read a text file, or an error naming it. Only regular files up to
/// [`MAX_FILE_BYTES`] are read.
pub fn read(path: &Path) -> Result<String, FixtureError> {
    let fail = |error| FixtureError::Read {
        path: path.to_path_buf(),
        error,
    };
    let meta = std::fs::metadata(path).map_err(fail)?;
    // Kernel files look regular but may block a read (/proc/kmsg) or never
    // end: no description of a robot lives there.
    let real = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    if real.starts_with("/proc") || real.starts_with("/sys") {
        return Err(fail(std::io::Error::other(
            "a kernel file, not a description (give a .toml file)",
        )));
    }
    if !meta.is_file() {
        return Err(fail(std::io::Error::other(
            "not a regular file (give a .toml file, not a device, folder or pipe)",
        )));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(fail(std::io::Error::other(format!(
            "{} bytes, over the limit of {MAX_FILE_BYTES}",
            meta.len()
        ))));
    }
    // Capped while reading too: the file may have grown (or been swapped)
    // since it was looked at.
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(std::fs::File::open(path).map_err(fail)?, MAX_FILE_BYTES + 1),
        &mut bytes,
    )
    .map_err(fail)?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let good = e.utf8_error().valid_up_to();
            let bytes = e.into_bytes();
            let before = String::from_utf8_lossy(&bytes[..good]);
            return Err(FixtureError::Invalid {
                path: path.to_path_buf(),
                at: LineColumn::of_offset(&before, good),
                message: format!(
                    "byte 0x{:02x} is not UTF-8 text: save the file as UTF-8",
                    bytes[good]
                ),
            });
        }
    };
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(fail(std::io::Error::other(format!(
            "grew over the limit of {MAX_FILE_BYTES} bytes while it was read"
        ))));
    }
    Ok(text)
}

/// Deserialize `text` (from `path`) into a raw schema, or a located error.
pub fn parse<T: for<'de> Deserialize<'de>>(path: &Path, text: &str) -> Result<T, FixtureError> {
    toml::from_str(text).map_err(|e| {
        let (at, message) = crate::location::describe_toml_error(text, &e);
        FixtureError::Invalid {
            path: path.to_path_buf(),
            at,
            message,
        }
    })
}

/// Parse and validate a motor description from `text`; `path` names it in
/// errors.
pub fn parse_motor(path: &Path, text: &str) -> Result<Motor, FixtureError> {
    let raw: RawMotor = parse(path, text)?;
    let check = Checker { path, text };
    let c = &raw.curve;
    let plateau = check.positive("curve.plateau_torque_mNm", &c.plateau_torque_mNm)?;
    let no_load = check.positive("curve.no_load_speed_rpm", &c.no_load_speed_rpm)?;
    let knee = check.range(
        "curve.knee_speed_rpm",
        &c.knee_speed_rpm,
        0.0,
        true,
        no_load * (1.0 - 1e-9),
    )?;
    let electrical = match &raw.electrical {
        None => None,
        Some(e) => {
            let loss = |key: &str, v: &Option<Spanned<f64>>| match v {
                None => Ok(0.0),
                Some(v) => check.range(key, v, 0.0, true, f64::MAX),
            };
            Some(DcMotor {
                supply_voltage: check
                    .positive("electrical.supply_voltage_V", &e.supply_voltage_V)?,
                winding_resistance: check.positive(
                    "electrical.winding_resistance_ohm",
                    &e.winding_resistance_ohm,
                )?,
                torque_constant: check.positive(
                    "electrical.torque_constant_mNm_per_A",
                    &e.torque_constant_mNm_per_A,
                )? * 1e-3,
                current_limit: check.positive("electrical.current_limit_A", &e.current_limit_A)?,
                coulomb_friction: loss("electrical.coulomb_friction_mNm", &e.coulomb_friction_mNm)?
                    * 1e-3,
                viscous_friction: loss(
                    "electrical.viscous_friction_mNm_per_krpm",
                    &e.viscous_friction_mNm_per_krpm,
                )? * 1e-3
                    / (1000.0 * RPM),
            })
        }
    };
    Ok(Motor {
        name: raw.name,
        curve: MotorCurve {
            plateau_torque: plateau * 1e-3,
            knee_speed: knee * RPM,
            no_load_speed: no_load * RPM,
        },
        electrical,
        source: path.to_path_buf(),
    })
}

/// Read a motor description file.
pub fn load_motor(path: &Path) -> Result<Motor, FixtureError> {
    parse_motor(path, &read(path)?)
}

/// A telemetry layout by built-in name (`taylroach-v1`, `octoroach-v1`)
/// or from a descriptor file.
pub fn load_layout(name_or_path: &str) -> Result<rig_wire::Layout, FixtureError> {
    if let Some(layout) = rig_wire::Layout::builtin(name_or_path) {
        return Ok(layout);
    }
    let path = Path::new(name_or_path);
    if !name_or_path.ends_with(".toml") && !path.exists() {
        return Err(FixtureError::Invalid {
            path: path.to_path_buf(),
            at: LineColumn { line: 1, column: 1 },
            message: format!(
                "no built-in telemetry layout of that name: give one of {} or a descriptor file (.toml)",
                rig_wire::Layout::builtin_names().join(", ")
            ),
        });
    }
    let text = read(path)?;
    rig_wire::Layout::from_toml(&text).map_err(|e| FixtureError::Invalid {
        path: path.to_path_buf(),
        at: LineColumn::of_span(&text, &e.span.clone().unwrap_or(0..0)),
        message: e.message,
    })
}

/// `target` as named inside `file`: relative to the file's folder, with
/// `..` folded away lexically so messages show a clean path.
pub fn relative_to(file: &Path, target: &Path) -> PathBuf {
    use std::path::Component;
    let joined = file.parent().unwrap_or(Path::new("")).join(target);
    let mut out = PathBuf::new();
    for part in joined.components() {
        match part {
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

/// Read a robot description file and the motor file it names (relative to
/// the robot file), or `motor_override` instead when given.
pub fn load_robot(path: &Path, motor_override: Option<&Path>) -> Result<Robot, FixtureError> {
    parse_robot(path, &read(path)?, motor_override)
}

/// The `[twin]` table: each key optional, the twin's default where absent.
fn twin_physics(check: &Checker, raw: Option<&RawTwin>) -> Result<TwinPhysics, FixtureError> {
    let empty = RawTwin::default();
    let raw = raw.unwrap_or(&empty);
    let d = TwinPhysics::default();
    let value = |key: &str, v: &Option<Spanned<f64>>, default: f64, scale: f64, max: f64| match v {
        None => Ok(default),
        Some(v) => check.range(key, v, 0.0, true, max).map(|x| x * scale),
    };
    let no_ground = RawGround::default();
    let g = raw.ground.as_ref().unwrap_or(&no_ground);
    let dg = d.ground;
    let ground = GroundModel {
        mu_standing: value(
            "twin.ground.mu_standing",
            &g.mu_standing,
            dg.mu_standing,
            1.0,
            5.0,
        )?,
        mu_running: value(
            "twin.ground.mu_running",
            &g.mu_running,
            dg.mu_running,
            1.0,
            5.0,
        )?,
        decay_hz: match &g.decay_hz {
            None => dg.decay_hz,
            Some(v) => check.positive("twin.ground.decay_hz", v)?,
        },
        trial_spread: value(
            "twin.ground.trial_spread",
            &g.trial_spread,
            dg.trial_spread,
            1.0,
            1.0,
        )?,
        slip_per_cycle_m: value(
            "twin.ground.slip_per_cycle_mm",
            &g.slip_per_cycle_mm,
            dg.slip_per_cycle_m,
            1e-3,
            1e3,
        )?,
        flexure_stiffness: match &g.flexure_stiffness_mNm_per_rad {
            None => dg.flexure_stiffness,
            Some(v) => check.positive("twin.ground.flexure_stiffness_mNm_per_rad", v)? * 1e-3,
        },
        flexure_damping: value(
            "twin.ground.flexure_damping_mNm_s_per_rad",
            &g.flexure_damping_mNm_s_per_rad,
            dg.flexure_damping,
            1e-3,
            1e3,
        )?,
        gait_moment_noise: value(
            "twin.ground.gait_moment_noise_mNm",
            &g.gait_moment_noise_mNm,
            dg.gait_moment_noise,
            1e-3,
            1e3,
        )?,
    };
    Ok(TwinPhysics {
        ground,
        command_lag_s: value(
            "twin.command_lag_ms",
            &raw.command_lag_ms,
            d.command_lag_s,
            1e-3,
            100.0,
        )?,
        tail_deadzone: value(
            "twin.tail_deadzone",
            &raw.tail_deadzone,
            d.tail_deadzone,
            1.0,
            0.99,
        )?,
        gyro_noise_deg_s: value(
            "twin.gyro_noise_deg_s",
            &raw.gyro_noise_deg_s,
            d.gyro_noise_deg_s,
            1.0,
            100.0,
        )?,
        gyro_bias_deg_s: value(
            "twin.gyro_bias_deg_s",
            &raw.gyro_bias_deg_s,
            d.gyro_bias_deg_s,
            1.0,
            100.0,
        )?,
        battery_spread: value(
            "twin.battery_spread",
            &raw.battery_spread,
            d.battery_spread,
            1.0,
            0.2,
        )?,
        held_rate_deg_s: value(
            "twin.held_rate_deg_s",
            &raw.held_rate_deg_s,
            d.held_rate_deg_s,
            1.0,
            100.0,
        )?,
        leg_lag_s: match &raw.leg_lag_s {
            None => d.leg_lag_s,
            Some(v) => check.range("twin.leg_lag_s", v, 0.001, true, 10.0)?,
        },
        stride_m: value("twin.stride_cm", &raw.stride_cm, d.stride_m, 1e-2, 100.0)?,
    })
}

/// The numeric value at dotted `key` of a TOML document, if there is one.
pub fn value_at(doc: &toml::Table, key: &str) -> Option<f64> {
    let mut parts = key.split('.');
    let mut item = doc.get(parts.next()?)?;
    for part in parts {
        item = item.as_table()?.get(part)?;
    }
    item.as_float()
        .or_else(|| item.as_integer().map(|i| i as f64))
}

/// Parse and validate a robot description from `text` (read from `path`,
/// against which its motor path is resolved).
pub fn parse_robot(
    path: &Path,
    text: &str,
    motor_override: Option<&Path>,
) -> Result<Robot, FixtureError> {
    let text = text.to_string();
    let raw: RawRobot = parse(path, &text)?;
    let motor_path = match motor_override {
        Some(p) => p.to_path_buf(),
        None => relative_to(path, Path::new(raw.motor.get_ref())),
    };
    let motor = load_motor(&motor_path)?;
    let check = Checker { path, text: &text };
    let (b, t, d) = (&raw.body, &raw.tail, &raw.drivetrain);
    let [stop_min, stop_max] = *t.range_deg.get_ref();
    if !(stop_min < 0.0 && stop_max > 0.0 && stop_max - stop_min < 360.0) {
        return Err(check.invalid(
            t.range_deg.span(),
            format!(
                "tail.range_deg = [{stop_min}, {stop_max}] is invalid: give [lower, upper] \
                 stops in degrees from straight back, lower < 0 < upper, spanning under 360"
            ),
        ));
    }
    let params = RobotParams {
        body_mass: check.positive("body.mass_g", &b.mass_g)? * 1e-3,
        body_yaw_inertia: check.positive("body.yaw_inertia_g_cm2", &b.yaw_inertia_g_cm2)? * 1e-7,
        body_half_length: check.positive("body.length_cm", &b.length_cm)? * 0.5e-2,
        body_half_width: check.positive("body.width_cm", &b.width_cm)? * 0.5e-2,
        tail: TailParams {
            length: check.positive("tail.length_cm", &t.length_cm)? * 1e-2,
            end_mass: check.positive("tail.end_mass_g", &t.end_mass_g)? * 1e-3,
            spar_mass: check.range("tail.spar_mass_g", &t.spar_mass_g, 0.0, true, f64::MAX)? * 1e-3,
            stop_min: stop_min * DEG,
            stop_max: stop_max * DEG,
            stop_restitution: check.range(
                "tail.stop_restitution",
                &t.stop_restitution,
                0.0,
                true,
                1.0,
            )?,
        },
        gear_ratio: check.positive("drivetrain.gear_ratio", &d.gear_ratio)?,
        back_drivable: d.back_drivable.unwrap_or(true),
        drivetrain_efficiency: check.range(
            "drivetrain.efficiency",
            &d.efficiency,
            0.0,
            false,
            1.0,
        )?,
        motor: motor.curve,
    };
    // The per-key checks above cover the model's own; this is a backstop.
    params.validate().map_err(|e| FixtureError::Invalid {
        path: path.to_path_buf(),
        at: LineColumn { line: 1, column: 1 },
        message: e.to_string(),
    })?;
    let twin = twin_physics(&check, raw.twin.as_ref())?;
    let doc: toml::Table = parse(path, &text)?;
    let mut unknowns = Vec::new();
    for u in &raw.unknown {
        let key = u.key.get_ref();
        let [lo, hi] = *u.bounds.get_ref();
        let Some(value) = value_at(&doc, key) else {
            return Err(check.invalid(
                u.key.span(),
                format!("unknown.key = \"{key}\" names no number in this file: give the dotted key of one, e.g. \"drivetrain.efficiency\""),
            ));
        };
        if !(lo.is_finite() && hi.is_finite() && lo < hi && (lo..=hi).contains(&value)) {
            return Err(check.invalid(
                u.bounds.span(),
                format!("unknown.bounds = [{lo}, {hi}] for {key}: give [low, high] with low < high around its value {value}"),
            ));
        }
        unknowns.push(Unknown {
            key: key.clone(),
            bounds: [lo, hi],
            value,
            why: u.why.clone().unwrap_or_default(),
        });
    }
    let _ = &raw.calibration;
    Ok(Robot {
        name: raw.name,
        params,
        twin,
        unknowns,
        motor,
        source: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOTOR: &str = r#"
name = "m"
[curve]
plateau_torque_mNm = 0.5
knee_speed_rpm = 3000
no_load_speed_rpm = 20000
"#;

    #[test]
    fn shipped_motor_physics_imply_its_curve() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/motors/didel-superslicks-7mm.toml");
        let m = load_motor(&path).unwrap();
        let truth = m
            .electrical
            .expect("the fixture has [electrical]")
            .true_curve();
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(
            rel(truth.plateau_torque, m.curve.plateau_torque) < 0.005,
            "{truth:?}"
        );
        assert!(
            rel(truth.knee_speed, m.curve.knee_speed) < 0.005,
            "{truth:?}"
        );
        assert!(
            rel(truth.no_load_speed, m.curve.no_load_speed) < 0.005,
            "{truth:?}"
        );
    }

    #[test]
    fn paths_in_a_file_are_relative_to_it() {
        let p = relative_to(
            Path::new("fixtures/robots/r.toml"),
            Path::new("../motors/m.toml"),
        );
        assert_eq!(p, Path::new("fixtures/motors/m.toml"));
        let p = relative_to(Path::new("r.toml"), Path::new("../m.toml"));
        assert_eq!(p, Path::new("../m.toml"));
    }

    #[test]
    fn motor_values_convert_to_si() {
        let m = parse_motor(Path::new("m.toml"), MOTOR).unwrap();
        assert_eq!(m.curve.plateau_torque, 0.5e-3);
        assert!((m.curve.no_load_speed - 20000.0 * RPM).abs() < 1e-9);
        assert!(m.electrical.is_none());
    }

    #[test]
    fn knee_above_no_load_is_located() {
        let text = MOTOR.replace("knee_speed_rpm = 3000", "knee_speed_rpm = 30000");
        let err = parse_motor(Path::new("m.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("m.toml:5:18: curve.knee_speed_rpm = 30000"),
            "{err}"
        );
        assert!(err.contains("at most"), "{err}");
    }

    #[test]
    fn unknown_key_names_the_key_and_line() {
        let text = MOTOR.replace("[curve]", "[curve]\nstall_torque = 1");
        let err = parse_motor(Path::new("m.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("m.toml:4:1: unknown field `stall_torque`"),
            "{err}"
        );
        assert!(!err.contains('\n'));
    }
}
