//! What a run says about each measure a claim names (`fixtures/paper.toml`'s
//! header lists them): the estimate and its intervals from `analysis`'s
//! statistics, a p-value per t-test, or an exact model number. `verdicts`
//! judges claims on it.

use crate::lab::Lab;
use crate::paper::Evidence;
use rig_analysis::stats::{
    Interval, mean_interval, prediction_interval, proportion_interval, rms_interval,
};

fn estimate(i: Interval) -> Evidence {
    Evidence::Estimate {
        value: i.value,
        low: i.low,
        high: i.high,
        lower: i.lower,
        upper: i.upper,
    }
}

fn or_none(i: Option<Interval>) -> Evidence {
    i.map_or(Evidence::None, estimate)
}

/// `|e|` over an interval of `e`: the smallest and largest it can be.
fn abs_range(low: f64, high: f64) -> (f64, f64) {
    if low <= 0.0 && high >= 0.0 {
        (0.0, low.abs().max(high.abs()))
    } else {
        (low.abs().min(high.abs()), low.abs().max(high.abs()))
    }
}

impl Lab {
    /// The closed-loop trials at `command` degrees.
    fn turns_at(&self, command: f64) -> Vec<&crate::lab::Turn> {
        self.turns
            .iter()
            .filter(|t| (t.command - command).abs() < 1e-9)
            .collect()
    }

    /// The model's error at `hz` as an interval: `(model − m) / m` over the
    /// run's interval of the measured mean `m`, in %, with the model itself
    /// run at both ends of the interval of the friction it was given (the
    /// slope protocol's few trials). Every end takes the worst of both, so
    /// the interval is conservative.
    fn model_error(&self, hz: f64) -> Option<Interval> {
        let p = self.predictions.iter().find(|p| (p.0 - hz).abs() < 1e-9)?;
        let (model_low, model_high) = self
            .prediction_bounds
            .iter()
            .find(|b| (b.0 - hz).abs() < 1e-9)
            .map_or((p.1, p.1), |b| (b.1, b.2));
        let m = mean_interval(self.open.at(hz)?)?;
        let err = |model: f64, measured: f64| (model - measured) / measured * 100.0;
        Some(Interval {
            value: err(p.1, m.value),
            low: err(model_low, m.high),
            high: err(model_high, m.low),
            lower: err(model_low, m.upper),
            upper: err(model_high, m.lower),
        })
    }

    /// A turn-path number over one way of turning's trials: `method` is a
    /// method's name (`*` for all), optionally with `@HZ` for the trials
    /// run at that leg frequency only.
    fn path_values(&self, method: &str, field: &str) -> Vec<f64> {
        let (method, hz) = match method.split_once('@') {
            Some((m, hz)) => match hz.parse::<f64>() {
                Ok(hz) => (m, Some(hz)),
                Err(_) => return Vec::new(),
            },
            None => (method, None),
        };
        self.paths
            .iter()
            .filter(|t| method == "*" || t.method == method)
            .filter(|t| hz.is_none_or(|hz| t.leg_hz.is_some_and(|f| (f - hz).abs() < 1e-9)))
            .filter_map(|t| t.get(field))
            .collect()
    }

    /// The run's evidence for `measure`; for a published number that is one
    /// trial (`single`), the timings compare with where one trial of the
    /// run's would fall, not with the interval of their mean.
    pub(crate) fn evidence(&self, measure: &str, single: bool) -> Evidence {
        let timing = |x: &[f64]| {
            if single {
                prediction_interval(x)
            } else {
                mean_interval(x)
            }
        };
        let (name, arg) = measure.split_once('@').unwrap_or((measure, ""));
        let num = arg.parse::<f64>().ok();
        let model = self.model.as_ref();
        let exact = |v: Option<f64>| v.map_or(Evidence::None, Evidence::Exact);
        match (name, num) {
            ("open_loop_mean", Some(hz)) => or_none(self.open.at(hz).and_then(mean_interval)),
            ("free_fall_mean", _) => or_none(mean_interval(&self.free_fall)),
            // The flicks' bounds intersected (lag.rs), in ms; the one-sided
            // limits are the same ends (bounds, not a distribution).
            ("free_fall_lag", _) => match rig_analysis::lag::battery_lag(&self.lags) {
                Ok((mid, low, high)) => Evidence::Estimate {
                    value: mid * 1e3,
                    low: low * 1e3,
                    high: high * 1e3,
                    lower: low * 1e3,
                    upper: high * 1e3,
                },
                Err(_) => Evidence::None,
            },
            ("closed_loop_rms", Some(c)) => {
                let errors: Vec<f64> = self.turns_at(c).iter().map(|t| t.error).collect();
                or_none(rms_interval(&errors))
            }
            ("closed_loop_max_abs", Some(c)) => {
                let turns = self.turns_at(c);
                exact(
                    (!turns.is_empty())
                        .then(|| turns.iter().map(|t| t.error.abs()).fold(0.0, f64::max)),
                )
            }
            ("closed_loop_stop_hits", Some(c)) => {
                let turns = self.turns_at(c);
                let hits = turns.iter().filter(|t| t.hit_stop).count();
                or_none(proportion_interval(hits, turns.len()))
            }
            ("closed_loop_reach_time", Some(c)) => {
                let times: Vec<f64> = self.turns_at(c).iter().filter_map(|t| t.reach_s).collect();
                or_none(timing(&times))
            }
            ("closed_loop_turn_rate", Some(c)) => {
                // c° over the mean time: the interval of the time, inverted.
                let times: Vec<f64> = self.turns_at(c).iter().filter_map(|t| t.reach_s).collect();
                or_none(mean_interval(&times).map(|i| Interval {
                    value: c / i.value,
                    low: c / i.high,
                    high: c / i.low.max(1e-9),
                    lower: c / i.upper,
                    upper: c / i.lower.max(1e-9),
                }))
            }
            ("closed_loop_half_time", Some(c)) => {
                let times: Vec<f64> = self.turns_at(c).iter().filter_map(|t| t.half_s).collect();
                or_none(timing(&times))
            }
            ("closed_loop_peak_time", Some(c)) => {
                let times: Vec<f64> = self.turns_at(c).iter().filter_map(|t| t.peak_s).collect();
                or_none(timing(&times))
            }
            ("closed_loop_done_time", Some(c)) => {
                let times: Vec<f64> = self.turns_at(c).iter().filter_map(|t| t.done_s).collect();
                or_none(timing(&times))
            }
            ("model_error", Some(hz)) => or_none(self.model_error(hz)),
            ("model_error_mean", _) => {
                let running: Vec<Interval> = self
                    .predictions
                    .iter()
                    .filter(|p| p.0 > 0.0)
                    .filter_map(|p| self.model_error(p.0))
                    .collect();
                if running.is_empty() {
                    return Evidence::None;
                }
                let n = running.len() as f64;
                let mean = |f: &dyn Fn(&Interval) -> f64| running.iter().map(f).sum::<f64>() / n;
                // Each frequency's |error| ranges over its own interval; the
                // mean's interval takes every one at its end (conservative).
                Evidence::Estimate {
                    value: mean(&|i| i.value.abs()),
                    low: mean(&|i| abs_range(i.low, i.high).0),
                    high: mean(&|i| abs_range(i.low, i.high).1),
                    lower: mean(&|i| abs_range(i.lower, i.upper).0),
                    upper: mean(&|i| abs_range(i.lower, i.upper).1),
                }
            }
            ("model_free_fall", _) => exact(model.map(|m| m.free_fall)),
            ("model_crossover_mu", _) => exact(model.and_then(|m| m.crossover.map(|c| c.0))),
            ("model_crossover_rate", _) => exact(model.and_then(|m| m.crossover.map(|c| c.1))),
            ("model_tail", Some(mu)) => exact(model.and_then(|m| {
                m.friction
                    .iter()
                    .find(|p| (p.0 - mu).abs() < 1e-9)
                    .map(|p| p.1)
            })),
            ("model_legs", Some(mu)) => exact(model.and_then(|m| {
                m.friction
                    .iter()
                    .find(|p| (p.0 - mu).abs() < 1e-9)
                    .map(|p| p.2)
            })),
            ("model_mass_optimum", _) => exact(model.map(|m| m.mass_optimum_g)),
            ("model_mass_fraction", _) => exact(model.map(|m| m.mass_fraction)),
            ("model_length_fraction", _) => exact(model.map(|m| m.length_fraction)),
            ("model_length_gain", _) => exact(model.map(|m| m.length_gain)),
            ("tail_step_settling", _) => or_none(mean_interval(
                &self.steps.iter().map(|s| s.0).collect::<Vec<_>>(),
            )),
            ("tail_step_error", _) => or_none(mean_interval(
                &self.steps.iter().map(|s| s.1).collect::<Vec<_>>(),
            )),
            // turn_path@METHOD:FIELD, the mean of a turn-path number over
            // one way of turning's trials (METHOD@HZ: at one leg frequency).
            ("turn_path", _) => {
                let Some((method, field)) = arg.split_once(':') else {
                    return Evidence::None;
                };
                or_none(timing(&self.path_values(method, field)))
            }
            // turn_path_ratio@A/B:FIELD, the ratio of two methods' means; its
            // interval takes each mean's interval at the ends that make it
            // widest (both means must be positive).
            ("turn_path_ratio", _) => {
                let Some((pair, field)) = arg.split_once(':') else {
                    return Evidence::None;
                };
                let Some((a, b)) = pair.split_once('/') else {
                    return Evidence::None;
                };
                let (Some(a), Some(b)) = (
                    mean_interval(&self.path_values(a, field)),
                    mean_interval(&self.path_values(b, field)),
                ) else {
                    return Evidence::None;
                };
                if a.low <= 0.0 || b.low <= 0.0 {
                    return Evidence::None;
                }
                Evidence::Estimate {
                    value: a.value / b.value,
                    low: a.low / b.high,
                    high: a.high / b.low,
                    lower: a.lower / b.upper,
                    upper: a.upper / b.lower,
                }
            }
            ("ttest", _) => {
                let mut p = Vec::new();
                for pair in arg.split(',') {
                    let Some((a, b)) = pair.split_once('-') else {
                        return Evidence::None;
                    };
                    match (a.parse(), b.parse()) {
                        (Ok(a), Ok(b)) => match self.ttest_p(a, b) {
                            Some(v) => p.push(v),
                            None => return Evidence::None,
                        },
                        _ => return Evidence::None,
                    }
                }
                Evidence::Tests(p)
            }
            _ => Evidence::None,
        }
    }
}
