//! Merging: the finished cells found under any number of folders (one per
//! shard, or one for all) become one table, `cells.csv` (a row per cell and
//! condition: the cell's values, seed, n, mean, sd, RMS, stop hits), and per
//! design point the stability of every claim's verdict over its seeds
//! (`rig_report::stability`), with `merge.md` saying what was merged and
//! what is missing. Cells are taken in the sweep's order, never in the
//! order found, and nothing written names a run folder, a time or a shard:
//! the same cells give the same bytes however they were sharded.

use crate::plan::CellRecord;
use crate::shard::finished_run;
use crate::{SweepError, io};
use rig_analysis::results::{load_results, summarize};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What a merge wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    /// Cells merged.
    pub cells: usize,
    /// Cells of the sweep not finished in any folder given.
    pub missing: Vec<String>,
    /// Files written, with a line on each.
    pub files: Vec<(PathBuf, String)>,
}

/// Every `cell.json` under `dir`: `dir` may be a cell folder's grandparent
/// (the sweep's folder), or the folder above it (a shard's `--out`).
fn cell_records(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let sweeps: Vec<PathBuf> = if dir.join("cells").is_dir() {
        vec![dir.to_path_buf()]
    } else {
        std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.join("cells").is_dir())
            .collect()
    };
    for sweep in sweeps {
        for entry in std::fs::read_dir(sweep.join("cells"))
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
        {
            let record = entry.path().join("cell.json");
            if record.is_file() {
                found.push(record);
            }
        }
    }
    found
}

/// Merge the finished cells under `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged, SweepError> {
    // Cell id → (record, its finished run). A cell finished in two folders
    // (a shard run twice) is the same run of the same inputs: the first
    // folder given wins.
    let mut found: BTreeMap<usize, (CellRecord, PathBuf)> = BTreeMap::new();
    let mut sweep: Option<(String, String)> = None;
    let mut total = None;
    for dir in dirs {
        if !dir.is_dir() {
            return Err(SweepError::Other(format!(
                "{}: not a folder (give the --out folders the shards ran in)",
                dir.display()
            )));
        }
        for path in cell_records(dir) {
            let text = std::fs::read_to_string(&path).map_err(io(&path))?;
            let record: CellRecord = serde_json::from_str(&text)
                .map_err(|e| SweepError::Other(format!("{}: {e}", path.display())))?;
            let this = (record.sweep.clone(), record.sweep_sha256.clone());
            match &sweep {
                None => sweep = Some(this),
                Some(s) if *s != this => {
                    return Err(SweepError::Other(format!(
                        "{}: a cell of sweep {} (file {}), not of sweep {} (file {}): merge one sweep at a time",
                        path.display(),
                        this.0,
                        &this.1[..12],
                        s.0,
                        &s.1[..12]
                    )));
                }
                Some(_) => {}
            }
            let cell_dir = path.parent().unwrap_or(Path::new("."));
            total = Some(record.total);
            if let Some(run) = finished_run(cell_dir) {
                found.entry(record.cell.index).or_insert((record, run));
            }
        }
    }
    let Some((name, _)) = sweep else {
        return Err(SweepError::Other(format!(
            "no cells under {}: give the folders `rig run --shard` wrote (its --out)",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let keys = found
        .values()
        .next()
        .map(|(r, _)| r.keys.clone())
        .unwrap_or_default();
    let mut files = Vec::new();

    // cells.csv: one row per cell and condition.
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["cell".into(), "point".into()];
    head.extend(keys.iter().cloned());
    head.extend(
        [
            "seed",
            "protocol",
            "kind",
            "leg_hz",
            "command_deg",
            "method",
            "n",
            "mean",
            "sd",
            "rms",
            "stop_hits",
            "unit",
        ]
        .map(String::from),
    );
    let csv_error = |e: csv::Error| SweepError::Other(format!("cells.csv: {e}"));
    w.write_record(&head).map_err(csv_error)?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for (record, run) in found.values() {
        let rows = load_results(&run.join("results.csv")).map_err(SweepError::Other)?;
        for s in summarize(&rows) {
            let mut row = vec![record.cell.id.clone(), record.cell.point.to_string()];
            row.extend(record.cell.params.iter().map(|(_, v)| v.to_string()));
            row.extend([
                record.cell.seed.to_string(),
                s.protocol,
                s.kind,
                opt(s.leg_hz),
                opt(s.command_deg),
                s.method,
                s.n.to_string(),
                s.mean.to_string(),
                s.sd.to_string(),
                s.rms.to_string(),
                s.stop_hits.to_string(),
                s.unit,
            ]);
            w.write_record(&row).map_err(csv_error)?;
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| SweepError::Other(format!("cells.csv: {e}")))?;
    let table = out.join("cells.csv");
    rig_campaign::store::write_atomic(&table, &bytes).map_err(io(&table))?;
    files.push((table, format!("{} cells, a row per condition", found.len())));

    // Per design point: the stability of each claim over its seeds.
    let mut points: BTreeMap<usize, Vec<&(CellRecord, PathBuf)>> = BTreeMap::new();
    for cell in found.values() {
        points.entry(cell.0.cell.point).or_default().push(cell);
    }
    let one_point = points.len() == 1;
    let mut md = String::new();
    let _ = writeln!(md, "# Sweep {name}: merged\n");
    let _ = writeln!(
        md,
        "{} cells merged over {} design points.\n",
        found.len(),
        points.len()
    );
    for (point, cells) in &points {
        let dirs: Vec<PathBuf> = cells.iter().map(|(_, run)| run.clone()).collect();
        let seeds: Vec<u64> = cells.iter().map(|(r, _)| r.cell.seed).collect();
        let folder = if one_point {
            out.to_path_buf()
        } else {
            out.join("points").join(format!("point-{point:03}"))
        };
        std::fs::create_dir_all(&folder).map_err(io(&folder))?;
        let written = rig_report::stability::write_stability(&dirs, &seeds, &folder)
            .map_err(|e| SweepError::Other(e.to_string()))?;
        let values = cells[0]
            .0
            .cell
            .params
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            md,
            "- point {point:03}{}: {} seeds",
            if values.is_empty() {
                String::new()
            } else {
                format!(" ({values})")
            },
            seeds.len()
        );
        for a in written {
            files.push((a.path, a.summary));
        }
    }
    // Figs. 6-7 from the twin, for a sweep over the tail.
    let all: Vec<(&CellRecord, &PathBuf)> = found.values().map(|(r, p)| (r, p)).collect();
    let design = crate::design::write_design(&all, out).map_err(SweepError::Other)?;
    if !design.is_empty() {
        let _ = writeln!(
            md,
            "\nDesign curves from the twin beside the model: design.md, design-*.svg."
        );
    }
    files.extend(design);
    let missing: Vec<String> = match total {
        Some(n) => (1..=n)
            .filter(|i| !found.contains_key(i))
            .map(|i| format!("cell-{i:05}"))
            .collect(),
        None => Vec::new(),
    };
    if !missing.is_empty() {
        let _ = writeln!(
            md,
            "\n**Not merged: {} cells not finished in the folders given** ({}). Run their shards again, then merge again.",
            missing.len(),
            missing.join(", ")
        );
    }
    let summary = out.join("merge.md");
    rig_campaign::store::write_atomic(&summary, md.as_bytes()).map_err(io(&summary))?;
    files.push((summary, "what was merged".into()));
    Ok(Merged {
        cells: found.len(),
        missing,
        files,
    })
}
