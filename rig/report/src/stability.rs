//! Verdict stability over seeds: the same campaign run with many seeds
//! (`rig run FILE --seeds 1..20`), each claim's share of each verdict, and
//! the claims whose minority verdict turns up in more than a tenth of the
//! runs that decided them ([`FRAGILE_SHARE`]: 2 of 20) marked fragile;
//! with the closed-loop stop hits pooled over every run, since a rate of
//! about 1 in 10 cannot be judged from ten trials. Written as
//! `stability.md` and `stability.csv` in the sweep's folder.

use crate::doc::{Block, csv, markdown};
use crate::lab::{Lab, f};
use crate::paper::{Role, Verdict, claims};
use crate::verdicts::judge;
use crate::{Artifact, ReportError, journal};
use rig_analysis::stats::proportion_interval;
use rig_campaign::store::write_atomic;
use std::path::{Path, PathBuf};

/// A claim whose minority verdict turns up in more than one in this many of
/// the runs that decided it is fragile: more than 2 of 20, and with fewer
/// seeds (a design point's 5) any minority at all, so the mark can be
/// earned by any number of runs.
pub const FRAGILE_SHARE: usize = 10;

/// How a claim's verdicts over the runs stand, from its counts
/// (consistent, inconsistent, not measured).
fn standing(n: &[usize; 3]) -> &'static str {
    let decided = n[0] + n[1];
    let minority = n[0].min(n[1]);
    if decided == 0 {
        "not measured"
    } else if minority * FRAGILE_SHARE > decided {
        "fragile"
    } else {
        "stable"
    }
}

/// Write the stability table of the runs in `dirs` (one per seed, listed in
/// `seeds`) into `out`.
pub fn write_stability(
    dirs: &[PathBuf],
    seeds: &[u64],
    out: &Path,
) -> Result<Vec<Artifact>, ReportError> {
    let claims = claims();
    let mut counts = vec![[0usize; 3]; claims.len()];
    let mut turns: Vec<(f64, usize, usize)> = Vec::new();
    for dir in dirs {
        let lab = Lab::gather(dir, journal(dir)?, &claims);
        for (i, j) in judge(&lab, &claims).iter().enumerate() {
            counts[i][match j.verdict {
                Verdict::Consistent => 0,
                Verdict::Inconsistent => 1,
                Verdict::NotMeasured => 2,
            }] += 1;
        }
        for t in &lab.turns {
            match turns.iter_mut().find(|x| (x.0 - t.command).abs() < 1e-9) {
                Some(x) => {
                    x.1 += usize::from(t.hit_stop);
                    x.2 += 1;
                }
                None => turns.push((t.command, usize::from(t.hit_stop), 1)),
            }
        }
    }
    let runs = dirs.len();
    let head: Vec<String> = [
        "claim",
        "role",
        "consistent",
        "inconsistent",
        "not measured",
        "stability",
    ]
    .map(String::from)
    .to_vec();
    let mut fragile = 0;
    let rows: Vec<Vec<String>> = claims
        .iter()
        .zip(&counts)
        .map(|(c, n)| {
            let stability = standing(n).to_string();
            fragile += usize::from(stability == "fragile");
            vec![
                c.id.clone(),
                match c.role {
                    Role::Calibration => "calibration".into(),
                    Role::Setting => "setting".into(),
                    Role::Prediction => format!("{:?}", c.kind).to_lowercase(),
                },
                n[0].to_string(),
                n[1].to_string(),
                n[2].to_string(),
                stability,
            ]
        })
        .collect();
    let hit_head: Vec<String> = [
        "commanded (°)",
        "trials",
        "stop hits",
        "rate",
        "95 % interval",
    ]
    .map(String::from)
    .to_vec();
    let pooled: Vec<_> = turns
        .iter()
        .map(|&(c, hits, n)| (c, hits, n, proportion_interval(hits, n)))
        .collect();
    let hit_rows: Vec<Vec<String>> = pooled
        .iter()
        .map(|(c, hits, n, i)| {
            vec![
                f(*c, 0),
                n.to_string(),
                hits.to_string(),
                i.map_or("–".into(), |i| f(i.value, 3)),
                i.map_or("–".into(), |i| {
                    format!("{} to {}", f(i.low, 3), f(i.high, 3))
                }),
            ]
        })
        .collect();
    let seeds_text = match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if seeds.len() > 1 => format!("seeds {a} to {b}"),
        (Some(a), _) => format!("seed {a}"),
        _ => "no seeds".into(),
    };
    let blocks = vec![
        Block::Heading(1, "Verdict stability over seeds".into()),
        Block::Para(format!(
            "The same campaign run {runs} times ({seeds_text}) on the emulated station; each claim's verdicts counted over the runs. A claim whose minority verdict turns up in more than one in {FRAGILE_SHARE} of the runs that decided it is fragile: {fragile} of {} are.",
            claims.len()
        )),
        Block::Table(head.clone(), rows.clone()),
        Block::Heading(2, "Stop hits pooled over every run".into()),
        Block::Para("Closed-loop trials whose tail hit its stop inside the control window, over all runs, with the Clopper–Pearson 95 % interval. A rate the paper states is judged on the pooled trials: consistent when the paper's rate lies inside the pooled interval.".into()),
        Block::Table(hit_head.clone(), hit_rows.clone()),
    ];
    let mut blocks = blocks;
    for c in claims
        .iter()
        .filter(|c| c.measure.starts_with("closed_loop_stop_hits@"))
    {
        let Some(command) = c
            .measure
            .split_once('@')
            .and_then(|(_, a)| a.parse::<f64>().ok())
        else {
            continue;
        };
        let Some(&(_, hits, n)) = turns.iter().find(|t| (t.0 - command).abs() < 1e-9) else {
            continue;
        };
        let paper_n = c.trials.unwrap_or(0);
        let paper = proportion_interval((c.value * paper_n as f64).round() as usize, paper_n);
        let pooled = proportion_interval(hits, n);
        if let Some(pooled) = pooled {
            let consistent = pooled.low <= c.value && c.value <= pooled.high;
            blocks.push(Block::Para(format!(
                "{} ({}): the paper's {} ({}) against {hits} of {n} pooled here, 95 % interval {} to {}: {}.{}",
                c.what,
                c.source,
                f(c.value, 3),
                paper.map_or(String::new(), |p| format!("{} of {paper_n}, its own interval {} to {}", (c.value * paper_n as f64).round(), f(p.low, 3), f(p.high, 3))),
                f(pooled.low, 3),
                f(pooled.high, 3),
                if consistent { "consistent" } else { "inconsistent" },
                match (&c.note, consistent) {
                    (Some(note), false) => format!(" Why: {note}."),
                    _ => String::new(),
                }
            )));
        }
    }
    let md = out.join("stability.md");
    let file = |path: &Path, text: &str| {
        write_atomic(path, text.as_bytes()).map_err(|e| ReportError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    file(&md, &markdown(&blocks))?;
    let csv_head: Vec<String> = [
        "claim_id",
        "role",
        "consistent_runs",
        "inconsistent_runs",
        "not_measured_runs",
        "stability",
    ]
    .map(String::from)
    .to_vec();
    let table = out.join("stability.csv");
    file(&table, &csv(&csv_head, &rows))?;
    let hits = out.join("stop-hits.csv");
    let hit_csv_head: Vec<String> = [
        "command_deg",
        "trials",
        "stop_hits",
        "rate",
        "low_95",
        "high_95",
    ]
    .map(String::from)
    .to_vec();
    let hit_csv: Vec<Vec<String>> = pooled
        .iter()
        .map(|(c, hits, n, i)| {
            vec![
                format!("{c}"),
                n.to_string(),
                hits.to_string(),
                i.map_or(String::new(), |i| format!("{}", i.value)),
                i.map_or(String::new(), |i| format!("{}", i.low)),
                i.map_or(String::new(), |i| format!("{}", i.high)),
            ]
        })
        .collect();
    file(&hits, &csv(&hit_csv_head, &hit_csv))?;
    Ok(vec![
        Artifact {
            path: md,
            summary: format!("verdict stability over {runs} runs: {fragile} fragile claims"),
        },
        Artifact {
            path: table,
            summary: "each claim's verdict counts".into(),
        },
        Artifact {
            path: hits,
            summary: "stop hits pooled over the runs".into(),
        },
    ])
}

#[cfg(test)]
mod tests {
    use super::standing;

    #[test]
    fn fragile_is_a_minority_of_more_than_a_tenth_for_any_number_of_runs() {
        assert_eq!(standing(&[18, 2, 0]), "stable");
        assert_eq!(standing(&[3, 17, 0]), "fragile");
        assert_eq!(standing(&[20, 0, 0]), "stable");
        // Five seeds: one run the other way is a fifth.
        assert_eq!(standing(&[4, 1, 0]), "fragile");
        assert_eq!(standing(&[0, 5, 0]), "stable");
        // Only the runs that decided count.
        assert_eq!(standing(&[9, 1, 10]), "stable");
        assert_eq!(standing(&[8, 1, 11]), "fragile");
        assert_eq!(standing(&[0, 0, 5]), "not measured");
    }
}
