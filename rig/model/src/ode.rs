//! An embedded explicit Runge–Kutta pair with error control, dense output
//! and event location (issue 18): Dormand and Prince's 5(4) pair as Hairer,
//! Nørsett and Wanner give it (DOPRI5: FSAL, so six evaluations of the
//! right-hand side a step; a PI step-size controller; a fourth-order
//! interpolant over each accepted step). The state is a fixed-size array,
//! so a step allocates nothing and the right-hand side is inlined.
//!
//! Events are the switches of the model (stick and slide, the motor
//! curve's kink, a tail stop): functions of time and state, positive while
//! the switch holds, whose fall through zero inside an accepted step is
//! located by the Illinois method on the interpolant; the integrator then
//! stands at the event's time with the interpolant's state (the caller keeps
//! the right-hand side on the switch's old branch until then, so the step
//! is smooth across it). The caller then changes what
//! the right-hand side does and goes on (`restart`). Times the caller must
//! stop at (the firmware's 1 ms ticks) are not events: `advance_to` lands on
//! them exactly by shortening the last step. No crate was found with all of
//! this on fixed-size state at this cost (the survey is in the issue's
//! notes); this sits under `dynamics`, which does not use it yet.

/// Tolerances of the local error, per component: `atol + rtol·|y|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
}

/// Why `advance_to` returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// It reached the time it was asked to reach.
    Reached,
    /// Event `index` changed sign; the integrator stands at its time.
    Event {
        /// Which event function.
        index: usize,
        /// When.
        t: f64,
    },
}

/// What stopped the integration short.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdeError {
    /// The step size fell below what the time's precision can resolve.
    StepTooSmall {
        /// Where.
        t: f64,
    },
    /// The right-hand side gave a value that is not finite.
    NotFinite {
        /// Where.
        t: f64,
    },
}

impl std::fmt::Display for OdeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OdeError::StepTooSmall { t } => write!(f, "the step size fell to nothing at t = {t} s"),
            OdeError::NotFinite { t } => write!(f, "the state is not finite at t = {t} s"),
        }
    }
}

impl std::error::Error for OdeError {}

/// Counts, for benchmarks and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Evaluations of the right-hand side.
    pub evaluations: u64,
    /// Steps accepted.
    pub accepted: u64,
    /// Steps rejected by the error test.
    pub rejected: u64,
}

// The Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, Solving ODEs I,
// table 5.2) and the coefficients of its dense output (ibid., eq. 6.12 as
// coded in dopri5.f).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// The step-size controller (dopri5.f's defaults): PI with beta 0.04.
const SAFETY: f64 = 0.9;
const BETA: f64 = 0.04;
const EXPONENT: f64 = 0.2 - BETA * 0.75;
const MOST_SHRINK: f64 = 0.2;
const MOST_GROWTH: f64 = 10.0;

/// The Dormand–Prince 5(4) integrator of an `N`-dimensional system.
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    t: f64,
    y: [f64; N],
    h: f64,
    h_max: f64,
    tolerance: Tolerance,
    /// The stages of the step last tried: `k[0]` is the derivative at
    /// (t, y), valid unless a restart is due; `k[6]` the derivative at the
    /// step's end (FSAL). Kept in place so a step copies nothing.
    k: [[f64; N]; 7],
    k1_valid: bool,
    /// The end state of the step last tried.
    y1: [f64; N],
    /// Error of the last accepted step, for the PI controller.
    error_before: f64,
    /// Whether the integrator stands where an event was just located: a
    /// crossing of (nearly) no time after it is that event's own residue.
    at_event: bool,
    counts: Counts,
}

/// The dense output of one accepted step from `(t0, y0)` with step `h`,
/// its coefficients worked out once (Hairer's `rcont`) so each point an
/// event's root finding asks for costs a few products a component.
struct DenseOutput<const N: usize> {
    y0: [f64; N],
    r2: [f64; N],
    r3: [f64; N],
    r4: [f64; N],
    r5: [f64; N],
}

impl<const N: usize> DenseOutput<N> {
    fn of(y0: &[f64; N], y1: &[f64; N], k: &[[f64; N]; 7], h: f64) -> Self {
        let mut d = DenseOutput {
            y0: *y0,
            r2: [0.0; N],
            r3: [0.0; N],
            r4: [0.0; N],
            r5: [0.0; N],
        };
        for i in 0..N {
            let r2 = y1[i] - y0[i];
            let r3 = h * k[0][i] - r2;
            d.r2[i] = r2;
            d.r3[i] = r3;
            d.r4[i] = r2 - h * k[6][i] - r3;
            d.r5[i] = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
        }
        d
    }

    /// The state at `t0 + theta·h`, `0 ≤ theta ≤ 1`.
    fn at(&self, theta: f64) -> [f64; N] {
        let mut out = [0.0; N];
        let one = 1.0 - theta;
        for (i, v) in out.iter_mut().enumerate() {
            *v = self.y0[i]
                + theta
                    * (self.r2[i] + one * (self.r3[i] + theta * (self.r4[i] + one * self.r5[i])));
        }
        out
    }
}

impl<const N: usize> Dopri5<N> {
    /// An integrator at `(t, y)` with a first step of `h` (shrunk at once if
    /// the error test wants; 0 or less: chosen from the right-hand side at
    /// the start, as Hairer's `hinit` does) and steps never longer than
    /// `h_max`.
    pub fn new(t: f64, y: [f64; N], h: f64, h_max: f64, tolerance: Tolerance) -> Self {
        Dopri5 {
            t,
            y,
            h: h.min(h_max),
            h_max,
            tolerance,
            k: [[0.0; N]; 7],
            k1_valid: false,
            y1: [0.0; N],
            error_before: 1e-4,
            at_event: false,
            counts: Counts::default(),
        }
    }

    /// The time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The state.
    pub fn y(&self) -> &[f64; N] {
        &self.y
    }

    /// The step size the next step will try.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// Counts so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Go on from `y` at the present time after a discontinuity (an event
    /// handled, a control changed): the stored derivative is stale and the
    /// controller's memory of the last error no longer applies.
    pub fn restart(&mut self, y: [f64; N]) {
        self.y = y;
        self.k1_valid = false;
        self.error_before = 1e-4;
    }

    /// A first step for a start with no history (Hairer, Nørsett & Wanner,
    /// II.4, as dopri5.f's `hinit`): the step whose explicit Euler error,
    /// estimated from a second derivative taken a small step on, would be
    /// about the tolerance, at most the time left. Costs one evaluation.
    ///
    /// Hairer's code also caps this at 100 times its trial step `0.01
    /// ‖y‖/‖y'‖`; that ratio means nothing for a system that starts at rest
    /// (its velocities sit at the absolute tolerance, so ‖y'‖ is huge) and
    /// made a flick's first steps a thousand times too short, ramping up
    /// tenfold a step. Without the cap a first step that is too long is
    /// rejected and shrunk like any other: the error test is the guard.
    fn initial_step<F>(&mut self, t_end: f64, f: &mut F) -> f64
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        let scale = |i: usize| self.tolerance.atol + self.tolerance.rtol * self.y[i].abs();
        let norm = |v: &dyn Fn(usize) -> f64| {
            ((0..N).map(|i| (v(i) / scale(i)).powi(2)).sum::<f64>() / N.max(1) as f64).sqrt()
        };
        let (d0, d1) = (norm(&|i| self.y[i]), norm(&|i| self.k[0][i]));
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let left = (t_end - self.t).max(f64::MIN_POSITIVE);
        let h0 = h0.min(left).min(self.h_max);
        let mut y1 = [0.0; N];
        for (i, v) in y1.iter_mut().enumerate() {
            *v = self.y[i] + h0 * self.k[0][i];
        }
        let mut f1 = [0.0; N];
        f(self.t + h0, &y1, &mut f1);
        self.counts.evaluations += 1;
        let d2 = norm(&|i| f1[i] - self.k[0][i]) / h0;
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(0.2)
        };
        h1.min(left).min(self.h_max)
    }

    /// One try of a step of `h` from the present state: the stages into
    /// `self.k`, the end state into `self.y1`; returns the error norm.
    #[inline(always)]
    fn try_step<F>(&mut self, h: f64, f: &mut F) -> f64
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        let (t, y) = (self.t, &self.y);
        let k = &mut self.k;
        let mut stage = [0.0; N];
        for i in 0..N {
            stage[i] = y[i] + h * A21 * k[0][i];
        }
        f(t + C2 * h, &stage, &mut k[1]);
        for i in 0..N {
            stage[i] = y[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
        }
        f(t + C3 * h, &stage, &mut k[2]);
        for i in 0..N {
            stage[i] = y[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
        }
        f(t + C4 * h, &stage, &mut k[3]);
        for i in 0..N {
            stage[i] = y[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
        }
        f(t + C5 * h, &stage, &mut k[4]);
        for i in 0..N {
            stage[i] = y[i]
                + h * (A61 * k[0][i]
                    + A62 * k[1][i]
                    + A63 * k[2][i]
                    + A64 * k[3][i]
                    + A65 * k[4][i]);
        }
        f(t + h, &stage, &mut k[5]);
        let y1 = &mut self.y1;
        for i in 0..N {
            y1[i] = y[i]
                + h * (A71 * k[0][i]
                    + A73 * k[2][i]
                    + A74 * k[3][i]
                    + A75 * k[4][i]
                    + A76 * k[5][i]);
        }
        f(t + h, y1, &mut k[6]);
        self.counts.evaluations += 6;
        let mut sum = 0.0;
        for i in 0..N {
            let e = h
                * (E1 * k[0][i]
                    + E3 * k[2][i]
                    + E4 * k[3][i]
                    + E5 * k[4][i]
                    + E6 * k[5][i]
                    + E7 * k[6][i]);
            let scale = self.tolerance.atol + self.tolerance.rtol * y[i].abs().max(y1[i].abs());
            sum += (e / scale) * (e / scale);
        }
        (sum / N.max(1) as f64).sqrt()
    }

    /// Integrate to `t_end`, or to the first sign change of one of the `M`
    /// event functions `g(t, y)`, whichever comes first. A root exactly at
    /// the start (the event just handled) does not count again.
    pub fn advance_to<F, G, const M: usize>(
        &mut self,
        t_end: f64,
        f: &mut F,
        g: &mut G,
    ) -> Result<Stop, OdeError>
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
        G: FnMut(f64, &[f64; N]) -> [f64; M],
    {
        self.advance_observed(t_end, f, g, &mut |_, _| {})
    }

    /// [`Self::advance_to`], calling `on_step(t, y)` after every accepted
    /// step that does not end in an event.
    pub fn advance_observed<F, G, O, const M: usize>(
        &mut self,
        t_end: f64,
        f: &mut F,
        g: &mut G,
        on_step: &mut O,
    ) -> Result<Stop, OdeError>
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
        G: FnMut(f64, &[f64; N]) -> [f64; M],
        O: FnMut(f64, &[f64; N]),
    {
        let mut g_start = g(self.t, &self.y);
        let mut not_finite = 0;
        while self.t < t_end {
            if !self.k1_valid {
                f(self.t, &self.y, &mut self.k[0]);
                self.counts.evaluations += 1;
                self.k1_valid = true;
            }
            if self.h <= 0.0 {
                self.h = self.initial_step(t_end, f);
            }
            let left = t_end - self.t;
            // Land on t_end exactly, without a sliver of a step after it.
            let (h, last) = if self.h >= left * (1.0 - 1e-12) {
                (left, true)
            } else {
                (self.h, false)
            };
            if h <= 4.0 * f64::EPSILON * self.t.abs().max(1e-300) {
                return Err(OdeError::StepTooSmall { t: self.t });
            }
            let error = self.try_step(h, f);
            if !error.is_finite() {
                // A step into a region where the right-hand side blows up:
                // shrink hard and try again, a bounded number of times.
                not_finite += 1;
                if not_finite > 40 || !self.k[0].iter().all(|v| v.is_finite()) {
                    return Err(OdeError::NotFinite { t: self.t });
                }
                self.h = h * MOST_SHRINK;
                self.counts.rejected += 1;
                continue;
            }
            not_finite = 0;
            // The controller needs a few digits of these powers, not
            // sixteen: single precision halves the cost of a step's
            // bookkeeping, and is as deterministic.
            let grow = f64::from((error as f32).powf(EXPONENT as f32));
            if error > 1.0 {
                self.counts.rejected += 1;
                self.h = h / (grow / SAFETY).min(1.0 / MOST_SHRINK);
                continue;
            }
            // Accepted: first, did an event happen inside it?
            let t0 = self.t;
            let t1 = t0 + h;
            let g_end = g(t1, &self.y1);
            // A crossing this soon after an event is that event's own
            // residue: the located time is exact to far less than this.
            let residue = 64.0 * f64::EPSILON * (1.0 + t0.abs()) + 1e-13 * h;
            let at_event = self.at_event;
            // The earliest crossing (the lowest index of equals); the dense
            // output is worked out only for a step that has one.
            let mut crossing: Option<(usize, f64)> = None;
            let mut dense: Option<DenseOutput<N>> = None;
            for i in 0..M {
                if !falls_through_zero(g_start[i], g_end[i]) {
                    continue;
                }
                let d = dense.get_or_insert_with(|| DenseOutput::of(&self.y, &self.y1, &self.k, h));
                let theta = illinois(
                    |theta| g(t0 + theta * h, &d.at(theta))[i],
                    g_start[i],
                    g_end[i],
                );
                if at_event && theta * h <= residue {
                    continue;
                }
                if crossing.is_none_or(|(_, first)| theta < first) {
                    crossing = Some((i, theta));
                }
            }
            self.at_event = false;
            if let Some((index, theta)) = crossing {
                // The state at the event from the step's interpolant: the
                // step was taken on the switch's old branch throughout, so
                // the interpolant is smooth across the event's time and as
                // accurate there as inside the step.
                let h_event = theta * h;
                let at = match dense {
                    Some(d) if theta < 1.0 => d.at(theta),
                    _ => self.y1,
                };
                self.t = if theta >= 1.0 { t1 } else { t0 + h_event };
                self.y = at;
                self.k1_valid = false;
                self.at_event = true;
                self.counts.accepted += 1;
                return Ok(Stop::Event { index, t: self.t });
            }
            self.counts.accepted += 1;
            self.t = if last { t_end } else { t1 };
            self.y = self.y1;
            self.k[0] = self.k[6];
            self.k1_valid = true;
            on_step(self.t, &self.y);
            g_start = g_end;
            let factor = (grow / f64::from((self.error_before as f32).powf(BETA as f32)) / SAFETY)
                .clamp(1.0 / MOST_GROWTH, 1.0 / MOST_SHRINK);
            self.error_before = error.max(1e-4);
            if !last {
                self.h = (h / factor).min(self.h_max);
            }
        }
        Ok(Stop::Reached)
    }
}

/// Whether an event function fell from above zero to zero or below: an
/// event function is positive while its switch holds, and the event is its
/// leaving. A function that starts on or below zero (a state on the surface
/// of the switch just taken, to rounding) and rises is no event.
fn falls_through_zero(before: f64, after: f64) -> bool {
    before > 0.0 && after <= 0.0
}

/// The root in [0, 1] of `g` (with `g(0) = g0 > 0`, `g(1) = g1 <= 0`) by the Illinois method, to about 1e-13 of the interval.
fn illinois<G: FnMut(f64) -> f64>(mut g: G, g0: f64, g1: f64) -> f64 {
    if g1 == 0.0 {
        return 1.0;
    }
    let (mut a, mut b, mut ga, mut gb) = (0.0, 1.0, g0, g1);
    let mut side = 0;
    for _ in 0..100 {
        let c = (a * gb - b * ga) / (gb - ga);
        let gc = g(c);
        if gc == 0.0 || (b - a).abs() < 1e-13 {
            return c;
        }
        if (gc < 0.0) == (gb < 0.0) {
            b = c;
            gb = gc;
            if side == -1 {
                ga /= 2.0;
            }
            side = -1;
        } else {
            a = c;
            ga = gc;
            if side == 1 {
                gb /= 2.0;
            }
            side = 1;
        }
    }
    // The secant end on the far side of the root: the event has happened
    // there, and not yet at a.
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIGHT: Tolerance = Tolerance {
        rtol: 1e-10,
        atol: 1e-12,
    };

    fn no_events(_: f64, _: &[f64; 1]) -> [f64; 0] {
        []
    }

    /// y' = −y from 1: e^−t. The error at t = 5 stays at the tolerance's
    /// size, and tightening the tolerance a hundredfold shrinks it.
    #[test]
    fn exponential_decay_is_exact_to_the_tolerance() {
        let mut errors = Vec::new();
        for rtol in [1e-6, 1e-8, 1e-10] {
            let tol = Tolerance {
                rtol,
                atol: rtol * 1e-2,
            };
            let mut s = Dopri5::new(0.0, [1.0], 1e-3, 1.0, tol);
            let stop = s
                .advance_to(
                    5.0,
                    &mut |_, y: &[f64; 1], d: &mut [f64; 1]| d[0] = -y[0],
                    &mut no_events,
                )
                .unwrap();
            assert_eq!(stop, Stop::Reached);
            assert_eq!(s.t(), 5.0, "lands on the end exactly");
            let error = (s.y()[0] - (-5.0f64).exp()).abs();
            assert!(
                error < 100.0 * rtol * (-5.0f64).exp(),
                "rtol {rtol}: error {error}"
            );
            errors.push(error);
        }
        assert!(errors[2] < errors[0] / 100.0, "{errors:?}");
    }

    /// The harmonic oscillator x'' = −x over five periods: cos t and −sin t,
    /// and far fewer steps than a fixed step of the same accuracy.
    #[test]
    fn an_oscillator_keeps_its_phase_over_five_periods() {
        let mut s = Dopri5::new(0.0, [1.0, 0.0], 1e-3, 1.0, TIGHT);
        let end = 10.0 * std::f64::consts::PI;
        s.advance_to(
            end,
            &mut |_, y: &[f64; 2], d: &mut [f64; 2]| {
                d[0] = y[1];
                d[1] = -y[0];
            },
            &mut |_, _: &[f64; 2]| -> [f64; 0] { [] },
        )
        .unwrap();
        assert!((s.y()[0] - 1.0).abs() < 1e-8, "{:?}", s.y());
        assert!(s.y()[1].abs() < 1e-8, "{:?}", s.y());
        let c = s.counts();
        assert!(c.accepted < 2000, "{c:?}");
        assert_eq!(
            c.evaluations,
            1 + 6 * (c.accepted + c.rejected),
            "FSAL: six a step"
        );
    }

    /// The interpolant between steps is of fourth order: mid-step values of
    /// e^−t are far better than a straight line's (1e-3 here), and halving
    /// the step divides their error by about 2^5.
    #[test]
    fn the_dense_output_is_of_fourth_order_inside_a_step() {
        let tol = Tolerance {
            rtol: 1e-8,
            atol: 1e-10,
        };
        let error_at = |h: f64, theta: f64| {
            let mut s = Dopri5::new(0.0, [1.0], h, h, tol);
            let mut f = |_: f64, y: &[f64; 1], d: &mut [f64; 1]| d[0] = -y[0];
            f(0.0, &[1.0], &mut s.k[0]);
            s.k1_valid = true;
            s.try_step(h, &mut f);
            let y = DenseOutput::of(&[1.0], &s.y1, &s.k, h).at(theta)[0];
            (y - (-h * theta).exp()).abs()
        };
        for theta in [0.25, 0.5, 0.75] {
            let (coarse, fine) = (error_at(0.1, theta), error_at(0.05, theta));
            assert!(coarse < 1e-8, "theta {theta}: {coarse}");
            assert!(coarse / fine > 16.0, "theta {theta}: {coarse} then {fine}");
        }
    }

    /// A ball dropped from 10 m under g: the event y = 0 is located at
    /// sqrt(2·10/g), the state there is on the ground, and going on after
    /// a bounce (velocity reversed) gives the next landing at three times
    /// that time.
    #[test]
    fn an_event_is_located_and_the_integration_goes_on_after_it() {
        let g0 = 9.81;
        let mut s = Dopri5::new(0.0, [10.0, 0.0], 1e-3, 0.5, TIGHT);
        let mut f = |_: f64, y: &[f64; 2], d: &mut [f64; 2]| {
            d[0] = y[1];
            d[1] = -g0;
        };
        let mut ground = |_: f64, y: &[f64; 2]| [y[0]];
        let fall = (2.0 * 10.0 / g0).sqrt();
        let stop = s.advance_to(10.0, &mut f, &mut ground).unwrap();
        match stop {
            Stop::Event { index: 0, t } => assert!((t - fall).abs() < 1e-10, "{t} against {fall}"),
            other => panic!("{other:?}"),
        }
        assert!(s.y()[0].abs() < 1e-9, "{:?}", s.y());
        let mut y = *s.y();
        y[1] = -y[1];
        s.restart(y);
        let stop = s.advance_to(10.0, &mut f, &mut ground).unwrap();
        match stop {
            Stop::Event { index: 0, t } => {
                assert!((t - 3.0 * fall).abs() < 1e-9, "{t} against {}", 3.0 * fall)
            }
            other => panic!("{other:?}"),
        }
    }

    /// Of two events in one step, the earlier is the one reported; and a
    /// time to stop at (a control tick) is landed on, never stepped over.
    #[test]
    fn the_earliest_of_two_events_is_reported_and_stop_times_are_exact() {
        let mut s = Dopri5::new(0.0, [0.0], 0.5, 1.0, TIGHT);
        let mut f = |_: f64, _: &[f64; 1], d: &mut [f64; 1]| d[0] = 1.0;
        let mut g = |_: f64, y: &[f64; 1]| [0.7 - y[0], 0.3 - y[0]];
        match s.advance_to(1.0, &mut f, &mut g).unwrap() {
            Stop::Event { index: 1, t } => assert!((t - 0.3).abs() < 1e-12, "{t}"),
            other => panic!("{other:?}"),
        }
        let mut ticks = 0;
        let mut s = Dopri5::new(0.0, [0.0], 0.01, 1.0, TIGHT);
        for k in 1..=10 {
            let tick = k as f64 * 1e-3;
            assert_eq!(
                s.advance_to(tick, &mut f, &mut |_, _: &[f64; 1]| -> [f64; 0] { [] })
                    .unwrap(),
                Stop::Reached
            );
            assert_eq!(s.t(), tick);
            ticks += 1;
        }
        assert_eq!(ticks, 10);
        assert!((s.y()[0] - 0.01).abs() < 1e-15);
    }

    /// Standing where an event was located, a state a rounding short of the
    /// event's surface does not report the same event again; away from an
    /// event the same crossing is reported.
    #[test]
    fn the_residue_of_an_event_just_handled_is_not_reported_again() {
        let mut f = |_: f64, _: &[f64; 1], d: &mut [f64; 1]| d[0] = 1.0;
        let mut g = |_: f64, y: &[f64; 1]| [0.3 - y[0], 0.7 - y[0]];
        let short = 0.3 - 1e-14;
        let mut s = Dopri5::new(0.3, [short], 0.5, 1.0, TIGHT);
        s.at_event = true;
        match s.advance_to(2.0, &mut f, &mut g).unwrap() {
            Stop::Event { index: 1, t } => assert!((t - 0.7).abs() < 1e-12, "{t}"),
            other => panic!("{other:?}"),
        }
        let mut s = Dopri5::new(0.3, [short], 0.5, 1.0, TIGHT);
        assert!(matches!(
            s.advance_to(2.0, &mut f, &mut g).unwrap(),
            Stop::Event { index: 0, .. }
        ));
    }

    /// An event is a fall through zero: a function that rises through zero
    /// (the inside of a switch just entered) is not reported.
    #[test]
    fn only_a_fall_through_zero_is_an_event() {
        let mut f = |_: f64, _: &[f64; 1], d: &mut [f64; 1]| d[0] = 1.0;
        let mut g = |_: f64, y: &[f64; 1]| [y[0] - 0.3, 0.8 - y[0]];
        let mut s = Dopri5::new(0.0, [0.0], 0.5, 1.0, TIGHT);
        match s.advance_to(2.0, &mut f, &mut g).unwrap() {
            Stop::Event { index: 1, t } => assert!((t - 0.8).abs() < 1e-12, "{t}"),
            other => panic!("{other:?}"),
        }
    }

    /// A start from rest (a ball let go, its velocity exactly zero, the
    /// absolute tolerance tiny) does not creep up from a microscopic first
    /// step: the first accepted step is within a few tenfold of the steps
    /// that follow, and the fall takes a handful of steps, not dozens.
    #[test]
    fn a_start_from_rest_takes_a_first_step_of_the_problem_s_size() {
        let tol = Tolerance {
            rtol: 1e-6,
            atol: 1e-12,
        };
        let mut s = Dopri5::new(0.0, [10.0, 0.0, 0.0], 0.0, 10.0, tol);
        let mut times = Vec::new();
        s.advance_observed(
            1.4,
            &mut |_, y: &[f64; 3], d: &mut [f64; 3]| {
                d[0] = y[1];
                d[1] = -9.81 + 0.1 * y[1] * y[1];
                d[2] = y[0];
            },
            &mut |_, _: &[f64; 3]| -> [f64; 0] { [] },
            &mut |t, _| times.push(t),
        )
        .unwrap();
        assert!(times[0] > 1e-3, "first step {:e} s", times[0]);
        assert!(times.len() < 30, "{} steps: {times:?}", times.len());
    }

    /// A right-hand side that is not finite is an error, not a hang.
    #[test]
    fn a_state_that_is_not_finite_is_an_error() {
        let mut s = Dopri5::new(0.0, [1.0], 1e-3, 1.0, TIGHT);
        let r = s.advance_to(
            1.0,
            &mut |_, _: &[f64; 1], d: &mut [f64; 1]| d[0] = f64::NAN,
            &mut no_events,
        );
        assert!(r.is_err(), "{r:?}");
    }
}
