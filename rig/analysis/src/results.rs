//! A run's `results.csv` read back and summarised per condition: trials,
//! mean, standard deviation, and for turns the RMS heading error and the
//! trials whose tail hit its stop (Table I's columns).

use std::path::Path;

/// One trial row of `results.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// Protocol name.
    pub protocol: String,
    /// Protocol kind.
    pub kind: String,
    /// Trial number.
    pub trial: usize,
    /// Leg frequency, Hz.
    pub leg_hz: Option<f64>,
    /// Commanded angle, degrees.
    pub command_deg: Option<f64>,
    /// The trial's result.
    pub result: f64,
    /// Its unit.
    pub unit: String,
    /// Whether the tail hit its stop.
    pub hit_stop: Option<bool>,
    /// How a turn-path trial turned (empty for other trials).
    pub method: String,
}

/// One condition of one protocol, summarised.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionSummary {
    /// Protocol name.
    pub protocol: String,
    /// Protocol kind.
    pub kind: String,
    /// Leg frequency, Hz.
    pub leg_hz: Option<f64>,
    /// Commanded angle, degrees.
    pub command_deg: Option<f64>,
    /// How a turn-path condition turned (empty for other protocols).
    pub method: String,
    /// Trials.
    pub n: usize,
    /// Mean result.
    pub mean: f64,
    /// Sample standard deviation (0 for one trial).
    pub sd: f64,
    /// Root mean square of the results (the RMS error for turns).
    pub rms: f64,
    /// Trials whose tail hit its stop.
    pub stop_hits: usize,
    /// The results' unit.
    pub unit: String,
}

/// Read `results.csv` (columns found by their header names).
pub fn load_results(path: &Path) -> Result<Vec<TrialRow>, String> {
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let headers = reader
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("{}: no column {name:?}", path.display()))
    };
    let [
        protocol,
        kind,
        trial,
        leg_hz,
        command_deg,
        result,
        unit,
        hit_stop,
    ] = [
        "protocol",
        "kind",
        "trial",
        "leg_hz",
        "command_deg",
        "result",
        "unit",
        "hit_stop",
    ]
    .map(column);
    let (protocol, kind, trial, leg_hz, command_deg, result, unit, hit_stop) = (
        protocol?,
        kind?,
        trial?,
        leg_hz?,
        command_deg?,
        result?,
        unit?,
        hit_stop?,
    );
    // Only runs with turn-path trials have it.
    let method = headers.iter().position(|h| h == "method");
    let mut rows = Vec::new();
    for record in reader.records() {
        let r = record.map_err(|e| format!("{}: {e}", path.display()))?;
        let opt = |i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok());
        rows.push(TrialRow {
            protocol: r.get(protocol).unwrap_or("").into(),
            kind: r.get(kind).unwrap_or("").into(),
            trial: r.get(trial).and_then(|v| v.parse().ok()).unwrap_or(0),
            leg_hz: opt(leg_hz),
            command_deg: opt(command_deg),
            result: opt(result).unwrap_or(f64::NAN),
            unit: r.get(unit).unwrap_or("").into(),
            hit_stop: r.get(hit_stop).and_then(|v| v.parse().ok()),
            method: method.and_then(|i| r.get(i)).unwrap_or("").into(),
        });
    }
    Ok(rows)
}

/// Group rows by protocol and condition, in order of first appearance.
pub fn summarize(rows: &[TrialRow]) -> Vec<ConditionSummary> {
    let mut out: Vec<ConditionSummary> = Vec::new();
    for row in rows {
        let same = |s: &ConditionSummary| {
            s.protocol == row.protocol
                && s.leg_hz == row.leg_hz
                && s.command_deg == row.command_deg
                && s.method == row.method
        };
        if out.iter().any(same) {
            continue;
        }
        let group: Vec<&TrialRow> = rows
            .iter()
            .filter(|r| {
                r.protocol == row.protocol
                    && r.leg_hz == row.leg_hz
                    && r.command_deg == row.command_deg
                    && r.method == row.method
            })
            .collect();
        let n = group.len();
        let mean = group.iter().map(|r| r.result).sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (group.iter().map(|r| (r.result - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let rms = (group.iter().map(|r| r.result * r.result).sum::<f64>() / n as f64).sqrt();
        out.push(ConditionSummary {
            protocol: row.protocol.clone(),
            kind: row.kind.clone(),
            leg_hz: row.leg_hz,
            command_deg: row.command_deg,
            method: row.method.clone(),
            n,
            mean,
            sd,
            rms,
            stop_hits: group.iter().filter(|r| r.hit_stop == Some(true)).count(),
            unit: row.unit.clone(),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(protocol: &str, hz: f64, result: f64) -> TrialRow {
        TrialRow {
            protocol: protocol.into(),
            kind: "open-loop-battery".into(),
            trial: 0,
            leg_hz: Some(hz),
            command_deg: None,
            result,
            unit: "deg/s".into(),
            hit_stop: None,
            method: String::new(),
        }
    }

    #[test]
    fn groups_by_condition_with_mean_sd_and_rms() {
        let rows = [row("a", 0.0, 1.0), row("a", 0.0, 3.0), row("a", 10.0, -4.0)];
        let s = summarize(&rows);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].n, s[0].mean), (2, 2.0));
        assert!((s[0].sd - 2f64.sqrt()).abs() < 1e-12);
        assert!((s[0].rms - 5f64.sqrt()).abs() < 1e-12);
        assert_eq!((s[1].n, s[1].sd, s[1].rms), (1, 0.0, 4.0));
    }
}
