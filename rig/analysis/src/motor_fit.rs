//! The torque–speed fit of a dynamometer sweep: least squares for the
//! piecewise-linear motor model of the paper's Fig. 5,
//! `T(ω) = min(P, a − s·ω)`: a current-limited plateau `P`, then a line
//! falling to zero at the no-load speed `a/s`, the two meeting at the knee
//! `(a − P)/s`.
//!
//! The breakpoint makes the problem non-linear, so every split of the
//! speed-sorted points into plateau and line is tried with ordinary least
//! squares on each side, the best is refined by Gauss–Newton on the whole
//! model, and the covariance `σ² (JᵀJ)⁻¹` gives Student-t 95 % intervals
//! (through the delta method for the knee and no-load speed).

use rig_model::MotorCurve;
use statrs::distribution::{ContinuousCDF, StudentsT};
use thiserror::Error;

/// One steady-state reading: shaft speed (rad/s) and torque (N·m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSpeedPoint {
    /// Shaft speed, rad/s.
    pub speed: f64,
    /// Shaft torque, N·m.
    pub torque: f64,
}

/// A fitted motor.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorFit {
    /// The fitted curve, SI.
    pub curve: MotorCurve,
    /// Half-widths of the 95 % intervals of plateau torque (N·m), knee speed
    /// and no-load speed (rad/s).
    pub ci95: [f64; 3],
    /// Each reading's residual (measured − fitted), N·m, in input order.
    pub residuals: Vec<f64>,
    /// Root-mean-square residual, N·m.
    pub residual_rms: f64,
    /// Readings used.
    pub readings: usize,
}

/// Why a sweep could not be fitted.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FitError {
    /// Too few readings on one side of the knee.
    #[error(
        "torque-speed fit needs at least 2 readings on the plateau and 2 on the falling line, and 4 in all; got {0} readings"
    )]
    TooFewPoints(usize),
    /// The readings show no falling line (or no plateau).
    #[error(
        "torque-speed fit found no knee: the readings do not show a plateau followed by a falling line"
    )]
    NoKnee,
}

/// Ordinary least squares of `torque = a − s·speed`: `(a, s)`.
fn line(points: &[TorqueSpeedPoint]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.speed).sum::<f64>() / n;
    let my = points.iter().map(|p| p.torque).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.speed - mx).powi(2)).sum();
    let sxy: f64 = points
        .iter()
        .map(|p| (p.speed - mx) * (p.torque - my))
        .sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = -sxy / sxx;
    Some((my + slope * mx, slope))
}

fn model(theta: [f64; 3], speed: f64) -> f64 {
    theta[0].min(theta[1] - theta[2] * speed)
}

fn sse(theta: [f64; 3], points: &[TorqueSpeedPoint]) -> f64 {
    points
        .iter()
        .map(|p| (p.torque - model(theta, p.speed)).powi(2))
        .sum()
}

/// Inverse of a symmetric 3×3 matrix, if it has one.
fn invert(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |r: usize, k: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        m[r1][k1] * m[r2][k2] - m[r1][k2] * m[r2][k1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    if det.abs() < f64::MIN_POSITIVE {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (r, row) in inv.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = c(k, r) / det;
        }
    }
    Some(inv)
}

/// `JᵀJ` and `Jᵀr` of the model at `theta`.
fn normal_equations(theta: [f64; 3], points: &[TorqueSpeedPoint]) -> ([[f64; 3]; 3], [f64; 3]) {
    let mut jtj = [[0.0; 3]; 3];
    let mut jtr = [0.0; 3];
    for p in points {
        let on_plateau = theta[0] <= theta[1] - theta[2] * p.speed;
        let j = if on_plateau {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, -p.speed]
        };
        let r = p.torque - model(theta, p.speed);
        for a in 0..3 {
            jtr[a] += j[a] * r;
            for b in 0..3 {
                jtj[a][b] += j[a] * j[b];
            }
        }
    }
    (jtj, jtr)
}

/// Fit the piecewise-linear curve to steady-state readings.
pub fn fit_motor(points: &[TorqueSpeedPoint]) -> Result<MotorFit, FitError> {
    let n = points.len();
    if n < 5 {
        return Err(FitError::TooFewPoints(n));
    }
    // Scale to order one so the normal equations stay well conditioned.
    let (ts, ws) = (
        points
            .iter()
            .map(|p| p.torque.abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE),
        points
            .iter()
            .map(|p| p.speed.abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE),
    );
    let mut sorted: Vec<TorqueSpeedPoint> = points
        .iter()
        .map(|p| TorqueSpeedPoint {
            speed: p.speed / ws,
            torque: p.torque / ts,
        })
        .collect();
    let scaled = sorted.clone();
    sorted.sort_by(|a, b| a.speed.total_cmp(&b.speed));

    let mut best: Option<([f64; 3], f64)> = None;
    for split in 2..=n - 2 {
        let plateau = sorted[..split].iter().map(|p| p.torque).sum::<f64>() / split as f64;
        let Some((a, s)) = line(&sorted[split..]) else {
            continue;
        };
        if s <= 0.0 {
            continue;
        }
        let theta = [plateau, a, s];
        let e = sse(theta, &sorted);
        if best.is_none_or(|(_, b)| e < b) {
            best = Some((theta, e));
        }
    }
    let (mut theta, _) = best.ok_or(FitError::NoKnee)?;
    for _ in 0..50 {
        let (jtj, jtr) = normal_equations(theta, &scaled);
        let Some(inv) = invert(jtj) else { break };
        let step: [f64; 3] = std::array::from_fn(|a| (0..3).map(|b| inv[a][b] * jtr[b]).sum());
        let next = [theta[0] + step[0], theta[1] + step[1], theta[2] + step[2]];
        if sse(next, &scaled) > sse(theta, &scaled) {
            break;
        }
        theta = next;
        if step.iter().all(|d| d.abs() < 1e-12) {
            break;
        }
    }
    let [p, a, s] = theta;
    if !(s > 0.0 && a > p && p > 0.0) {
        return Err(FitError::NoKnee);
    }
    let (jtj, _) = normal_equations(theta, &scaled);
    let cov = invert(jtj).ok_or(FitError::NoKnee)?;
    let dof = (n - 3) as f64;
    let sigma2 = sse(theta, &scaled) / dof;
    let t = StudentsT::new(0.0, 1.0, dof)
        .expect("positive dof")
        .inverse_cdf(0.975);
    let spread = |g: [f64; 3]| {
        let var: f64 = (0..3)
            .map(|i| (0..3).map(|k| g[i] * cov[i][k] * g[k]).sum::<f64>())
            .sum();
        t * (sigma2 * var).max(0.0).sqrt()
    };
    let knee_grad = [-1.0 / s, 1.0 / s, -(a - p) / (s * s)];
    let no_load_grad = [0.0, 1.0 / s, -a / (s * s)];
    let residuals: Vec<f64> = scaled
        .iter()
        .map(|q| (q.torque - model(theta, q.speed)) * ts)
        .collect();
    let residual_rms = (residuals.iter().map(|r| r * r).sum::<f64>() / n as f64).sqrt();
    Ok(MotorFit {
        curve: MotorCurve {
            plateau_torque: p * ts,
            knee_speed: (a - p) / s * ws,
            no_load_speed: a / s * ws,
        },
        ci95: [
            spread([1.0, 0.0, 0.0]) * ts,
            spread(knee_grad) * ws,
            spread(no_load_grad) * ws,
        ],
        residuals,
        residual_rms,
        readings: n,
    })
}

impl MotorFit {
    /// The fitted curve sampled at `n` speeds from 0 to no-load, as
    /// `(speed rad/s, torque N·m)`: the line of the Fig. 5 plot.
    pub fn curve_points(&self, n: usize) -> Vec<(f64, f64)> {
        let top = self.curve.no_load_speed;
        (0..n.max(2))
            .map(|i| {
                let w = top * i as f64 / (n.max(2) - 1) as f64;
                (w, self.curve.torque(w, 1.0))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> MotorCurve {
        MotorCurve {
            plateau_torque: 0.768e-3,
            knee_speed: 361.0,
            no_load_speed: 2408.0,
        }
    }

    /// A deterministic pseudo-noise in ±amplitude.
    fn wobble(i: usize, amplitude: f64) -> f64 {
        let x = ((i as f64 * 12.9898).sin() * 43758.5453).fract();
        (2.0 * x.abs() - 1.0) * amplitude
    }

    fn sweep(noise: f64) -> Vec<TorqueSpeedPoint> {
        let c = truth();
        let speeds = (1..=8)
            .map(|i| f64::from(i) * 40.0)
            .chain((1..=10).map(|i| 500.0 + f64::from(i) * 180.0));
        speeds
            .enumerate()
            .map(|(i, w)| TorqueSpeedPoint {
                speed: w,
                torque: c.torque(w, 1.0) + wobble(i, noise),
            })
            .collect()
    }

    #[test]
    fn exact_readings_give_the_exact_curve() {
        let f = fit_motor(&sweep(0.0)).unwrap();
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(
            rel(f.curve.plateau_torque, truth().plateau_torque) < 1e-9,
            "{:?}",
            f.curve
        );
        assert!(
            rel(f.curve.knee_speed, truth().knee_speed) < 1e-6,
            "{:?}",
            f.curve
        );
        assert!(
            rel(f.curve.no_load_speed, truth().no_load_speed) < 1e-9,
            "{:?}",
            f.curve
        );
        assert!(f.residual_rms < 1e-15);
    }

    #[test]
    fn noisy_readings_land_within_their_intervals() {
        let f = fit_motor(&sweep(0.01e-3)).unwrap();
        let t = truth();
        assert!(
            (f.curve.plateau_torque - t.plateau_torque).abs() <= f.ci95[0],
            "{f:?}"
        );
        assert!(
            (f.curve.knee_speed - t.knee_speed).abs() <= f.ci95[1],
            "{f:?}"
        );
        assert!(
            (f.curve.no_load_speed - t.no_load_speed).abs() <= f.ci95[2],
            "{f:?}"
        );
        assert!(f.ci95.iter().all(|c| *c > 0.0));
        assert_eq!(f.residuals.len(), 18);
    }

    #[test]
    fn too_few_or_shapeless_readings_are_errors() {
        assert_eq!(fit_motor(&sweep(0.0)[..3]), Err(FitError::TooFewPoints(3)));
        let rising: Vec<_> = (1..10)
            .map(|i| TorqueSpeedPoint {
                speed: f64::from(i),
                torque: f64::from(i),
            })
            .collect();
        assert_eq!(fit_motor(&rising), Err(FitError::NoKnee));
    }

    #[test]
    fn curve_points_run_from_stall_to_no_load() {
        let f = fit_motor(&sweep(0.0)).unwrap();
        let pts = f.curve_points(11);
        assert_eq!(pts.len(), 11);
        assert!((pts[0].1 - f.curve.plateau_torque).abs() < 1e-15);
        assert!(pts[10].1.abs() < 1e-15);
    }
}
