//! A sweep's cells and shards. Cells come in one fixed order (the grid's
//! design points, the first axis outermost, each with every seed in the
//! file's order), numbered from 1; shard K of N is cells K, K+N, K+2N, …, so
//! a shard's cells are known from the sweep file alone and any shard can be
//! run (or run again) by itself. Each cell gets its own folder with the
//! robot file the cell's values make, a station file that uses it, and
//! `cell.json` saying what the cell is: an ordinary run's inputs.

use crate::file::Sweep;
use crate::{SweepError, io};
use rig_campaign::fixtures::relative_to;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One cell: a design point and a seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Its name (`cell-00001`), its folder's name.
    pub id: String,
    /// Its number in the sweep's order, from 1.
    pub index: usize,
    /// Its design point, from 1 (`point-001` names it).
    pub point: usize,
    /// The robot-file values of its design point, in the axes' order.
    pub params: Vec<(String, f64)>,
    /// The campaign seed it runs with.
    pub seed: u64,
}

/// Every cell of `sweep`, in its order.
pub fn cells(sweep: &Sweep) -> Vec<Cell> {
    let mut out = Vec::with_capacity(sweep.cell_count());
    for point in 0..sweep.points() {
        // Mixed radix, the last axis fastest.
        let mut rest = point;
        let mut params = vec![(String::new(), 0.0); sweep.axes.len()];
        for (i, axis) in sweep.axes.iter().enumerate().rev() {
            params[i] = (axis.key.clone(), axis.values[rest % axis.values.len()]);
            rest /= axis.values.len();
        }
        for &seed in &sweep.seeds {
            let index = out.len() + 1;
            out.push(Cell {
                id: format!("cell-{index:05}"),
                index,
                point: point + 1,
                params: params.clone(),
                seed,
            });
        }
    }
    out
}

/// A shard, `k` of `n` (from 1): which cells it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardOf {
    /// This shard, from 1.
    pub k: usize,
    /// Shards in all.
    pub n: usize,
}

impl std::str::FromStr for ShardOf {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: give K/N with 1 <= K <= N, e.g. 3/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || k > n || n > 100_000 {
            return Err(bad());
        }
        Ok(ShardOf { k, n })
    }
}

impl std::fmt::Display for ShardOf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl ShardOf {
    /// Whether `cell` is in this shard.
    pub fn has(&self, cell: &Cell) -> bool {
        (cell.index - 1) % self.n == self.k - 1
    }
}

/// The sweep's folder under `out`.
pub fn sweep_dir(out: &Path, sweep: &Sweep) -> PathBuf {
    out.join(&sweep.name)
}

/// A cell's folder under the sweep's folder.
pub fn cell_dir(sweep_dir: &Path, cell: &Cell) -> PathBuf {
    sweep_dir.join("cells").join(&cell.id)
}

/// What `cell.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellRecord {
    /// The sweep's name.
    pub sweep: String,
    /// SHA-256 of the sweep file's text: cells of different sweeps never
    /// merge.
    pub sweep_sha256: String,
    /// The cell.
    pub cell: Cell,
    /// The axes' keys, in order.
    pub keys: Vec<String>,
    /// Cells in the whole sweep, so a merge of some shards can say which
    /// are missing.
    pub total: usize,
}

/// `text` with every string that names an existing file relative to
/// `file` made absolute, so the text still means the same from another
/// folder.
fn anchored(file: &Path, text: &str) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    fn walk(file: &Path, table: &mut dyn toml_edit::TableLike) {
        for (_, item) in table.iter_mut() {
            if let Some(t) = item.as_table_like_mut() {
                walk(file, t);
            } else if let Some(v) = item.as_value_mut()
                && let Some(s) = v.as_str()
                && !Path::new(s).is_absolute()
            {
                let target = relative_to(file, Path::new(s));
                if target.is_file()
                    && let Ok(real) = target.canonicalize()
                {
                    let decor = v.decor().clone();
                    *v = toml_edit::Value::from(real.display().to_string());
                    *v.decor_mut() = decor;
                }
            }
        }
    }
    walk(file, doc.as_table_mut());
    Ok(doc.to_string())
}

/// Write a cell's folder: `robot.toml` (the station's robot file with the
/// cell's values), `station.toml` (the station, using it) and `cell.json`.
/// Returns the station file. Writing the same cell again writes the same
/// bytes.
pub fn write_cell(sweep: &Sweep, cell: &Cell, dir: &Path) -> Result<PathBuf, SweepError> {
    let failed = |message: String| SweepError::Cell {
        cell: cell.id.clone(),
        message,
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut station_text =
        std::fs::read_to_string(&sweep.station_file).map_err(io(&sweep.station_file))?;
    if let Some(robot) = sweep
        .station
        .robot
        .as_ref()
        .filter(|_| !cell.params.is_empty())
    {
        let mut text =
            std::fs::read_to_string(&robot.robot.source).map_err(io(&robot.robot.source))?;
        for (key, value) in &cell.params {
            text = rig_analysis::calibrate::set_value(&text, key, *value).map_err(failed)?;
        }
        let robot_file = dir.join("robot.toml");
        write(
            &robot_file,
            &anchored(&robot.robot.source, &text).map_err(failed)?,
        )?;
        let mut doc: toml_edit::DocumentMut =
            station_text.parse().map_err(|e| failed(format!("{e}")))?;
        doc["robot"]["robot"] = toml_edit::value(
            robot_file
                .canonicalize()
                .map_err(io(&robot_file))?
                .display()
                .to_string(),
        );
        station_text = doc.to_string();
    }
    let station_file = dir.join("station.toml");
    write(
        &station_file,
        &anchored(&sweep.station_file, &station_text).map_err(failed)?,
    )?;
    let record = CellRecord {
        sweep: sweep.name.clone(),
        sweep_sha256: rig_campaign::record::sha256_hex(sweep.text.as_bytes()),
        cell: cell.clone(),
        keys: sweep.axes.iter().map(|a| a.key.clone()).collect(),
        total: sweep.cell_count(),
    };
    let json = serde_json::to_string_pretty(&record).map_err(|e| failed(e.to_string()))?;
    write(&dir.join("cell.json"), &(json + "\n"))?;
    Ok(station_file)
}

fn write(path: &Path, text: &str) -> Result<(), SweepError> {
    rig_campaign::store::write_atomic(path, text.as_bytes()).map_err(io(path))
}

/// The shard specification of shard `of` (what a scheduler's task runs):
/// the sweep file, the shard and its cells.
pub fn shard_spec(sweep: &Sweep, of: ShardOf) -> serde_json::Value {
    let cells: Vec<String> = cells(sweep)
        .into_iter()
        .filter(|c| of.has(c))
        .map(|c| c.id)
        .collect();
    serde_json::json!({
        "sweep": sweep.name,
        "sweep_file": sweep.source.display().to_string(),
        "shard": of.to_string(),
        "command": format!("rig run --shard {of} {}", sweep.source.display()),
        "cells": cells,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_cell_once() {
        let cells: Vec<Cell> = (1..=17)
            .map(|i| Cell {
                id: format!("cell-{i:05}"),
                index: i,
                point: 1,
                params: vec![],
                seed: i as u64,
            })
            .collect();
        for n in [1, 2, 3, 8, 17, 20] {
            let mut seen = vec![0; cells.len()];
            for k in 1..=n {
                let of = ShardOf { k, n };
                for (i, c) in cells.iter().enumerate() {
                    if of.has(c) {
                        seen[i] += 1;
                    }
                }
            }
            assert!(seen.iter().all(|&s| s == 1), "n = {n}: {seen:?}");
        }
    }

    #[test]
    fn a_shard_is_k_of_n_or_a_clear_error() {
        assert_eq!("3/8".parse::<ShardOf>(), Ok(ShardOf { k: 3, n: 8 }));
        for bad in ["0/8", "9/8", "x/8", "3", "3/0", ""] {
            let e = bad.parse::<ShardOf>().unwrap_err();
            assert!(e.contains("give K/N"), "{bad}: {e}");
        }
    }
}
