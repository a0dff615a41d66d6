//! What a path on the floor measures (issue 16, the paper's V-C and
//! Figs. 14–15): a trial's poses (time, position, heading, from the tracker
//! or the twin) around a 90° turn become the turn's time, its radius, the
//! speed before, during and after it, the heading error and the path
//! length. The campaign's turn-path protocol hands the poses in; the report
//! renders the results. Pure functions: no I/O, no clock.
//!
//! Definitions (each a choice the paper leaves open, stated so a lab can
//! redo it by hand):
//! - the heading *before* is the mean over the `window` before the turn
//!   command, the heading *after* the mean over the `window` before the
//!   straight run after the turn ends (`end_t`); the turn is their
//!   difference;
//! - the turn *time* runs from the heading's first crossing of 10 % of the
//!   turn to its first crossing of 90 % (linear between samples), as a rise
//!   time is read;
//! - the *radius* is the circle fitted to the positions over that 10–90 %
//!   stretch: the algebraic (Kåsa) fit, refined by Gauss–Newton on the
//!   geometric distances, which removes the algebraic fit's bias on short,
//!   noisy arcs; a straight stretch has no finite radius;
//! - *speeds* are path lengths over time, on positions taken every
//!   [`SPEED_STEP_S`] so that tracking noise adds little length.

/// Poses are thinned to one per this many seconds before lengths are summed.
/// Noise across a step of length `d` adds about `σ²/d` to it (2σ² of
/// variance across, over 2d): at 0.32 m/s a 20 ms step is 6.4 mm, and a
/// camera's 0.3 mm adds 0.2 % (a 10 ms step measured 1.3 %); the chords
/// under-run an arc turning at 8 rad/s (a 4 cm radius) by 0.1 %.
pub const SPEED_STEP_S: f64 = 0.020;

/// One tracked pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Time, s.
    pub t: f64,
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Heading, degrees, unwrapped (continuous through ±180°).
    pub heading_deg: f64,
}

/// What one turn measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnMetrics {
    /// The heading's change, after less before, degrees.
    pub turn_deg: f64,
    /// Turn less target (signed in the turn's direction), degrees.
    pub heading_error_deg: f64,
    /// Heading from 10 % to 90 % of the turn, s.
    pub turn_time_s: f64,
    /// When the heading crossed 10 % and 90 % of the turn, s.
    pub turn_span_s: (f64, f64),
    /// Radius of the circle fitted over the 10–90 % stretch, m (infinite for
    /// a straight one).
    pub radius_m: f64,
    /// Speed over the window before the command, m/s.
    pub speed_before: f64,
    /// Speed over the 10–90 % stretch, m/s.
    pub speed_during: f64,
    /// Speed over the window before `end_t`, m/s.
    pub speed_after: f64,
    /// Path length of the whole trial, m.
    pub path_length_m: f64,
}

impl TurnMetrics {
    /// The radius in body lengths of `body_length_m`.
    pub fn radius_body_lengths(&self, body_length_m: f64) -> f64 {
        self.radius_m / body_length_m
    }

    /// How much slower the robot ran during the turn than before it, % of
    /// the speed before (negative: faster).
    pub fn slowdown_pct(&self) -> f64 {
        (1.0 - self.speed_during / self.speed_before) * 100.0
    }
}

/// Why a path measures nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// Too few poses, or times that do not increase.
    #[error("the path has {0}: give at least 3 poses in increasing time")]
    TooShort(String),
    /// No poses in a window the metrics need.
    #[error("no poses {0}")]
    EmptyWindow(String),
    /// The heading did not change enough to call it a turn.
    #[error("the heading changed by {0:.1}°: too little to time a turn")]
    NoTurn(f64),
    /// The heading never reached 90 % of its final change.
    #[error("the heading never reached 90 % of its {0:.1}° change")]
    NeverReached(f64),
}

/// The metrics of a turn commanded at `command_t` towards `target_deg`
/// (signed), the straight run after it ending at `end_t`, with headings
/// averaged over `window` s before the command and before `end_t`.
pub fn turn_metrics(
    poses: &[Pose],
    command_t: f64,
    end_t: f64,
    target_deg: f64,
    window: f64,
) -> Result<TurnMetrics, PathError> {
    if poses.len() < 3 {
        return Err(PathError::TooShort(format!("{} poses", poses.len())));
    }
    // NaN times count as not increasing.
    if poses
        .windows(2)
        .any(|w| w[1].t.partial_cmp(&w[0].t) != Some(std::cmp::Ordering::Greater))
    {
        return Err(PathError::TooShort("times that do not increase".into()));
    }
    let last_t = end_t.min(poses[poses.len() - 1].t);
    let before: Vec<&Pose> = poses
        .iter()
        .filter(|p| p.t >= command_t - window && p.t <= command_t)
        .collect();
    let after: Vec<&Pose> = poses
        .iter()
        .filter(|p| p.t >= last_t - window && p.t <= last_t)
        .collect();
    if before.is_empty() {
        return Err(PathError::EmptyWindow(format!(
            "in the {window} s before the command at {command_t} s"
        )));
    }
    if after.is_empty() || last_t <= command_t {
        return Err(PathError::EmptyWindow(format!(
            "in the {window} s before the run after the turn ends at {end_t} s"
        )));
    }
    let mean = |ps: &[&Pose]| ps.iter().map(|p| p.heading_deg).sum::<f64>() / ps.len() as f64;
    let heading_before = mean(&before);
    let heading_after = mean(&after);
    let turn = heading_after - heading_before;
    // Below 5° a 10–90 % time is mostly noise.
    if turn.abs() < 5.0 {
        return Err(PathError::NoTurn(turn));
    }
    let crossing = |fraction: f64| {
        let level = heading_before + fraction * turn;
        let above = |p: &Pose| (p.heading_deg - level) * turn.signum() >= 0.0;
        let start = poses.partition_point(|p| p.t < command_t).max(1);
        (start..poses.len()).find(|&i| above(&poses[i])).map(|i| {
            let (a, b) = (poses[i - 1], poses[i]);
            if above(&a) {
                return a.t;
            }
            a.t + (level - a.heading_deg) / (b.heading_deg - a.heading_deg) * (b.t - a.t)
        })
    };
    let t10 = crossing(0.1).ok_or(PathError::NeverReached(turn))?;
    let t90 = crossing(0.9).ok_or(PathError::NeverReached(turn))?;
    let during: Vec<Pose> = poses
        .iter()
        .filter(|p| p.t >= t10 && p.t <= t90)
        .copied()
        .collect();
    let radius_m = if during.len() >= 3 {
        fit_circle(&during).map_or(f64::INFINITY, |c| c.radius)
    } else {
        f64::INFINITY
    };
    let span = |from: f64, to: f64| {
        let inside: Vec<Pose> = poses
            .iter()
            .filter(|p| p.t >= from && p.t <= to)
            .copied()
            .collect();
        let duration = inside.last().map_or(0.0, |l| l.t) - inside.first().map_or(0.0, |f| f.t);
        if duration > 0.0 {
            path_length(&inside) / duration
        } else {
            f64::NAN
        }
    };
    Ok(TurnMetrics {
        turn_deg: turn,
        heading_error_deg: (turn - target_deg) * target_deg.signum(),
        turn_time_s: t90 - t10,
        turn_span_s: (t10, t90),
        radius_m,
        speed_before: span(command_t - window, command_t),
        speed_during: span(t10, t90),
        speed_after: span(last_t - window, last_t),
        path_length_m: path_length(poses),
    })
}

/// Length of the path through `poses`, thinned to one pose per
/// [`SPEED_STEP_S`] (the last pose always counts), m.
pub fn path_length(poses: &[Pose]) -> f64 {
    let Some(first) = poses.first() else {
        return 0.0;
    };
    let mut length = 0.0;
    let mut at = *first;
    for (i, p) in poses.iter().enumerate().skip(1) {
        if p.t - at.t >= SPEED_STEP_S - 1e-12 || i == poses.len() - 1 {
            length += (p.x - at.x).hypot(p.y - at.y);
            at = *p;
        }
    }
    length
}

/// A fitted circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, m.
    pub centre: [f64; 2],
    /// Radius, m.
    pub radius: f64,
}

/// The circle through `poses`' positions: Kåsa's algebraic fit, then
/// Gauss–Newton on the geometric distances. `None` when the points are
/// (numerically) on a line, or fewer than 3.
pub fn fit_circle(poses: &[Pose]) -> Option<Circle> {
    if poses.len() < 3 {
        return None;
    }
    // Centred coordinates keep the normal equations well conditioned.
    let n = poses.len() as f64;
    let (mx, my) = (
        poses.iter().map(|p| p.x).sum::<f64>() / n,
        poses.iter().map(|p| p.y).sum::<f64>() / n,
    );
    let points: Vec<[f64; 2]> = poses.iter().map(|p| [p.x - mx, p.y - my]).collect();
    let spread = points
        .iter()
        .map(|[x, y]| x.hypot(*y))
        .fold(0.0_f64, f64::max);
    if spread == 0.0 {
        return None;
    }
    // x² + y² + a x + b y + c = 0, least squares in (a, b, c).
    let rows: Vec<f64> = points.iter().flat_map(|[x, y]| [*x, *y, 1.0]).collect();
    let design = nalgebra::DMatrix::from_row_slice(points.len(), 3, &rows);
    let rhs = nalgebra::DVector::from_iterator(
        points.len(),
        points.iter().map(|[x, y]| -(x * x + y * y)),
    );
    let svd = design.svd(true, true);
    // A line: the smallest singular value is noise-sized against the points'
    // spread; the centre runs off to infinity.
    let singular = &svd.singular_values;
    if singular.min() <= 1e-9 * singular.max() {
        return None;
    }
    let solution = svd.solve(&rhs, 1e-15).ok()?;
    let (a, b, c) = (solution[0], solution[1], solution[2]);
    let mut centre = [-a / 2.0, -b / 2.0];
    let r2 = centre[0] * centre[0] + centre[1] * centre[1] - c;
    if r2.is_nan() || r2 <= 0.0 {
        return None;
    }
    let mut radius = r2.sqrt();
    // Geometric refinement: minimise Σ (|p − c| − r)².
    for _ in 0..50 {
        let mut jtj = nalgebra::Matrix3::<f64>::zeros();
        let mut jtr = nalgebra::Vector3::<f64>::zeros();
        for [x, y] in &points {
            let (dx, dy) = (x - centre[0], y - centre[1]);
            let d = dx.hypot(dy);
            if d == 0.0 {
                continue;
            }
            let residual = d - radius;
            let j = nalgebra::Vector3::new(-dx / d, -dy / d, -1.0);
            jtj += j * j.transpose();
            jtr += j * residual;
        }
        let Some(step) = jtj.lu().solve(&(-jtr)) else {
            break;
        };
        centre[0] += step[0];
        centre[1] += step[1];
        radius += step[2];
        if step.norm() <= 1e-12 * (1.0 + radius.abs()) {
            break;
        }
    }
    // A radius a million times the points' spread is a line by any reading.
    if !radius.is_finite() || radius.abs() > 1e6 * spread {
        return None;
    }
    Some(Circle {
        centre: [centre[0] + mx, centre[1] + my],
        radius: radius.abs(),
    })
}

/// Degrees unwrapped so that no step between neighbours exceeds 180°.
pub fn unwrap_degrees(headings: &mut [f64]) {
    let mut offset = 0.0;
    for i in 1..headings.len() {
        let raw = headings[i] + offset;
        let jump = raw - headings[i - 1];
        let turns = (jump / 360.0).round();
        offset -= turns * 360.0;
        headings[i] = raw - turns * 360.0;
    }
}

#[cfg(test)]
#[path = "path_tests.rs"]
mod tests;
