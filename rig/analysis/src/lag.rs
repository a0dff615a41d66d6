//! The tail motor's lag from a flick's telemetry (paper IV-A: "the motor
//! does not start developing torque exactly at zero seconds … a lag of 5
//! milliseconds"): the delay between the command the telemetry shows and
//! the torque the body's yaw rate reveals.
//!
//! The model's free-fall response to full effort from rest, `r(t)`, is
//! computed once for the trial's tail angle; the measured yaw rate is fitted
//! as `c + k · r(t − t₀ − τ)`, with `t₀` the command's onset found in the
//! telemetry. `c` takes the rate the robot had when let go, `k` what the
//! model gets wrong about the motor's strength; the lag `τ` is found by a
//! search on a 0.1 ms grid refined by a parabola.
//!
//! The telemetry dates the command only to its sample interval (6.7 ms at
//! 150 Hz): it began somewhere in `[t_{i−1}, t_i − 1 ms]`, while the rate's
//! rise dates the torque to a fraction of a millisecond. So each flick
//! bounds the lag, `torque − latest ≤ lag ≤ torque − earliest`, and a
//! battery's lag lies in every flick's bounds: [`battery_lag`] intersects
//! them. Where the command's phase within the sample interval varies from
//! flick to flick (a real link's timing does) the intersection closes in;
//! where it does not (the twin's link in virtual time is exact) it stays a
//! sample interval wide, and says so. The mean of the per-flick estimates
//! from the interval's middle would be biased by that fixed phase, and its
//! t interval blind to it.

use rig_model::{Ground, Inputs, Integration, RobotParams, Simulator, State};

/// The response is kept at this spacing, s.
const RESPONSE_DT_S: f64 = 1e-4;
/// The fit uses samples from this long before the onset…, s.
const BEFORE_S: f64 = 0.02;
/// …to this long after the torque starts, s: the first of the rise, where
/// the response is the current-limited torque's and the lag shows; later
/// the motor's speed limit (which the battery moves and the model cannot
/// know) shapes the rate, and a free gain trades lag against it. The torque's
/// start is found first with the window to [`MAX_LAG_S`] past the onset.
const RISE_S: f64 = 0.025;
/// Lags searched, s.
const MAX_LAG_S: f64 = 0.03;

/// One flick's lag fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagFit {
    /// The lag, s.
    pub lag_s: f64,
    /// Measured over modelled rate.
    pub gain: f64,
    /// Rate before the flick, °/s.
    pub offset_deg_s: f64,
    /// RMS residual of the fit, °/s.
    pub rms_deg_s: f64,
    /// The lag's standard error from the fit (least squares: 2σ² over the
    /// sum of squares' curvature in the lag), s.
    pub lag_sd_s: f64,
}

/// The model's yaw rate (°/s) every [`RESPONSE_DT_S`] after full negative
/// effort (the flick's direction) starts at rest in the air, tail at
/// relative angle `psi` (rad).
pub fn free_fall_response(params: &RobotParams, psi: f64, duration_s: f64) -> Vec<f64> {
    let mut sim = Simulator::with_integration(
        *params,
        State::at_rest(params, 0.0, psi),
        Integration::default(),
    );
    let n = (duration_s / RESPONSE_DT_S).ceil() as usize + 1;
    let inputs = Inputs {
        tail_effort: -1.0,
        body_moment: 0.0,
    };
    let mut out = Vec::with_capacity(n);
    out.push(0.0);
    for _ in 1..n {
        sim.advance(RESPONSE_DT_S, &inputs, &Ground::FREE_FALL);
        out.push(sim.state().theta_dot.to_degrees());
    }
    out
}

fn response_at(response: &[f64], t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let x = t / RESPONSE_DT_S;
    let i = x.floor() as usize;
    if i + 1 >= response.len() {
        return *response.last().unwrap_or(&0.0);
    }
    let f = x - i as f64;
    response[i] + f * (response[i + 1] - response[i])
}

/// Least squares of `y ≈ c + k x`: (c, k, sum of squared residuals).
fn line_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let k = sxy / sxx;
    let c = my - k * mx;
    let sse = x.iter().zip(y).map(|(a, b)| (b - c - k * a).powi(2)).sum();
    Some((c, k, sse))
}

/// Fit the lag of one flick: telemetry `times` (s) and yaw rate `rate`
/// (°/s), the command's `onset` (s, as `trials::onset` finds it), and the
/// model's `response` from [`free_fall_response`].
pub fn fit_lag(
    times: &[f64],
    rate: &[f64],
    onset: f64,
    response: &[f64],
) -> Result<LagFit, String> {
    let first = fit_in(times, rate, onset, response, onset + MAX_LAG_S + RISE_S)?;
    fit_in(times, rate, onset, response, onset + first.lag_s + RISE_S)
}

/// The lag search over the samples from `onset − BEFORE_S` to `until`.
fn fit_in(
    times: &[f64],
    rate: &[f64],
    onset: f64,
    response: &[f64],
    until: f64,
) -> Result<LagFit, String> {
    let window: Vec<(f64, f64)> = times
        .iter()
        .zip(rate)
        .filter(|(t, _)| **t >= onset - BEFORE_S && **t <= until)
        .map(|(t, r)| (*t, *r))
        .collect();
    if window.len() < 6 {
        return Err(format!(
            "only {} telemetry samples around the flick's start: a lag needs at least 6",
            window.len()
        ));
    }
    let y: Vec<f64> = window.iter().map(|w| w.1).collect();
    let sse_at = |lag: f64| {
        let x: Vec<f64> = window
            .iter()
            .map(|w| response_at(response, w.0 - onset - lag))
            .collect();
        line_fit(&x, &y)
    };
    let steps = (MAX_LAG_S / RESPONSE_DT_S).round() as usize;
    let mut best: Option<(usize, f64)> = None;
    let mut sses = Vec::with_capacity(steps + 1);
    for i in 0..=steps {
        let sse = sse_at(i as f64 * RESPONSE_DT_S).map_or(f64::INFINITY, |f| f.2);
        sses.push(sse);
        if best.is_none_or(|b| sse < b.1) {
            best = Some((i, sse));
        }
    }
    let (i, _) = best.ok_or("no lag fits")?;
    if !sses[i].is_finite() {
        return Err("the yaw rate does not follow the model's response at any lag".into());
    }
    // A best lag at either end of the search is no minimum: the rate does
    // not look like the response there.
    if i == 0 || i == steps {
        return Err(format!(
            "the best lag is at the end of the search ({:.1} ms): the yaw rate does not rise as the model's does",
            i as f64 * RESPONSE_DT_S * 1e3
        ));
    }
    // A parabola through the best grid point and its neighbours.
    let mut lag = i as f64 * RESPONSE_DT_S;
    let mut curvature = f64::NAN;
    if i > 0 && i < steps {
        let (a, b, c) = (sses[i - 1], sses[i], sses[i + 1]);
        let bend = a - 2.0 * b + c;
        if bend > 0.0 {
            lag += 0.5 * (a - c) / bend * RESPONSE_DT_S;
            curvature = bend / (RESPONSE_DT_S * RESPONSE_DT_S);
        }
    }
    let (offset, gain, sse) = sse_at(lag).ok_or("no lag fits")?;
    let dof = (y.len() as f64 - 3.0).max(1.0);
    Ok(LagFit {
        lag_s: lag,
        gain,
        offset_deg_s: offset,
        rms_deg_s: (sse / y.len() as f64).sqrt(),
        lag_sd_s: (2.0 * sse / dof / curvature).sqrt(),
    })
}

/// How far a flick's bounds are widened past the command's sample interval:
/// three of the fit's standard errors, and the response's 0.1 ms grid.
pub fn fit_margin(fit: &LagFit) -> f64 {
    let sd = if fit.lag_sd_s.is_finite() {
        fit.lag_sd_s
    } else {
        RESPONSE_DT_S
    };
    3.0 * sd + RESPONSE_DT_S
}

/// A battery's lag: the intersection of its flicks' bounds `(low, high)`
/// (each already widened by its [`fit_margin`]), as `(middle, low, high)`,
/// s. `Err` when the bounds do not overlap: the flicks disagree about the
/// lag beyond their resolution (a lag that varies, or a model that does not
/// fit).
pub fn battery_lag(bounds: &[(f64, f64)]) -> Result<(f64, f64, f64), String> {
    if bounds.is_empty() {
        return Err("no flick gave a lag".into());
    }
    let low = bounds.iter().map(|b| b.0).fold(f64::NEG_INFINITY, f64::max);
    let high = bounds.iter().map(|b| b.1).fold(f64::INFINITY, f64::min);
    if low > high {
        return Err(format!(
            "the flicks' bounds do not overlap ({:.2} ms above {:.2} ms)",
            low * 1e3,
            high * 1e3
        ));
    }
    Ok((0.5 * (low + high), low, high))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> RobotParams {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/robots/taylroach.toml");
        rig_campaign::load_robot(&root, None).unwrap().params
    }

    #[test]
    fn a_known_lag_is_found_in_a_sampled_response() {
        let p = params();
        let response = free_fall_response(&p, (-125.0_f64).to_radians(), 0.15);
        // Sampled at 150 Hz from an arbitrary phase, with an offset and a
        // gain the model does not know.
        for (lag, phase) in [(0.005, 0.0013), (0.012, 0.0041)] {
            let onset = 0.1;
            let times: Vec<f64> = (0..40).map(|i| phase + f64::from(i) / 150.0).collect();
            let rate: Vec<f64> = times
                .iter()
                .map(|t| 3.0 + 0.9 * response_at(&response, t - onset - lag))
                .collect();
            let fit = fit_lag(&times, &rate, onset, &response).unwrap();
            assert!((fit.lag_s - lag).abs() < 2e-4, "{lag}: {fit:?}");
            assert!((fit.gain - 0.9).abs() < 0.01 && (fit.offset_deg_s - 3.0).abs() < 0.5);
        }
    }

    #[test]
    fn bounds_intersect_to_the_lag_and_disagreeing_ones_are_refused() {
        let (mid, low, high) =
            battery_lag(&[(0.002, 0.007), (0.004, 0.009), (0.0045, 0.0065)]).unwrap();
        assert!((low - 0.0045).abs() < 1e-12 && (high - 0.0065).abs() < 1e-12);
        assert!((mid - 0.0055).abs() < 1e-12);
        assert!(battery_lag(&[(0.001, 0.002), (0.005, 0.006)]).is_err());
        assert!(battery_lag(&[]).is_err());
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let response = vec![0.0, 1.0, 2.0];
        assert!(fit_lag(&[0.0, 0.1], &[0.0, 0.0], 0.05, &response).is_err());
    }
}
