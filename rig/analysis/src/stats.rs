//! The statistics the paper uses: mean, standard deviation, standard error
//! and a 95 % confidence interval from Student's t distribution; the RMS
//! error of Table I; Student's (pooled) and Welch's two-sample t-tests with
//! two-sided p-values; and Holm's correction for testing every pair of leg
//! frequencies. Distributions come from `statrs`.

use statrs::distribution::{Beta, ContinuousCDF, Normal, StudentsT};

/// A sample described.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Describe {
    /// Observations.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one observation.
    pub sd: f64,
    /// Standard error of the mean.
    pub se: f64,
    /// Half-width of the 95 % confidence interval of the mean (t, n − 1
    /// degrees of freedom); NaN for one observation.
    pub ci95: f64,
}

/// Describe `x` (which must not be empty).
pub fn describe(x: &[f64]) -> Describe {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let se = sd / (n as f64).sqrt();
    let ci95 = if n > 1 {
        t_quantile(0.975, (n - 1) as f64) * se
    } else {
        f64::NAN
    };
    Describe {
        n,
        mean,
        sd,
        se,
        ci95,
    }
}

/// Root mean square of `x`: Table I's RMS error when `x` are the errors.
pub fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// The `p` quantile of Student's t with `df` degrees of freedom.
/// NaN when `df` is not a positive number (results too large to square
/// give an infinite or undefined one).
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |d| d.inverse_cdf(p))
}

/// The `p` quantile of the standard normal distribution.
pub fn z_quantile(p: f64) -> f64 {
    Normal::new(0.0, 1.0)
        .expect("the standard normal")
        .inverse_cdf(p)
}

/// The two-sided p-value of a standard normal statistic `z`.
pub fn z_two_sided(z: f64) -> f64 {
    2.0 * Normal::new(0.0, 1.0)
        .expect("the standard normal")
        .cdf(-z.abs())
}

/// A two-sample t-test's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TTest {
    /// The t statistic (mean of `a` minus mean of `b`, over its standard error).
    pub t: f64,
    /// Degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// NaN when `df` is not a positive number.
fn two_sided(t: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |d| 2.0 * d.cdf(-t.abs()))
}

/// Student's two-sample t-test with pooled variance.
pub fn student_t(a: &[f64], b: &[f64]) -> TTest {
    let (da, db) = (describe(a), describe(b));
    let (na, nb) = (da.n as f64, db.n as f64);
    let df = na + nb - 2.0;
    let pooled = ((na - 1.0) * da.sd * da.sd + (nb - 1.0) * db.sd * db.sd) / df;
    let t = (da.mean - db.mean) / (pooled * (1.0 / na + 1.0 / nb)).sqrt();
    TTest {
        t,
        df,
        p: two_sided(t, df),
    }
}

/// Welch's two-sample t-test (unequal variances, Welch–Satterthwaite df).
pub fn welch_t(a: &[f64], b: &[f64]) -> TTest {
    let (da, db) = (describe(a), describe(b));
    let (va, vb) = (da.sd * da.sd / da.n as f64, db.sd * db.sd / db.n as f64);
    let t = (da.mean - db.mean) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (da.n as f64 - 1.0) + vb * vb / (db.n as f64 - 1.0));
    TTest {
        t,
        df,
        p: two_sided(t, df),
    }
}

/// An estimate with its two-sided 95 % interval and its one-sided 95 %
/// limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The estimate.
    pub value: f64,
    /// Lower end of the two-sided 95 % interval.
    pub low: f64,
    /// Upper end of the two-sided 95 % interval.
    pub high: f64,
    /// One-sided 95 % lower limit.
    pub lower: f64,
    /// One-sided 95 % upper limit.
    pub upper: f64,
}

/// The mean of `x` with Student's t intervals (n − 1 degrees of freedom);
/// `None` for fewer than two observations.
pub fn mean_interval(x: &[f64]) -> Option<Interval> {
    if x.len() < 2 {
        return None;
    }
    let d = describe(x);
    let one = t_quantile(0.95, (d.n - 1) as f64) * d.se;
    Some(Interval {
        value: d.mean,
        low: d.mean - d.ci95,
        high: d.mean + d.ci95,
        lower: d.mean - one,
        upper: d.mean + one,
    })
}

/// Where one more observation like `x` would fall: Student's t prediction
/// intervals, `mean ± t · sd · √(1 + 1/n)`. For comparing a single
/// published trial with a run's trials.
pub fn prediction_interval(x: &[f64]) -> Option<Interval> {
    if x.len() < 2 {
        return None;
    }
    let d = describe(x);
    let df = (d.n - 1) as f64;
    let spread = d.sd * (1.0 + 1.0 / d.n as f64).sqrt();
    let two = t_quantile(0.975, df) * spread;
    let one = t_quantile(0.95, df) * spread;
    Some(Interval {
        value: d.mean,
        low: d.mean - two,
        high: d.mean + two,
        lower: d.mean - one,
        upper: d.mean + one,
    })
}

/// The RMS of `errors` with intervals: Student's t interval of the mean
/// squared error, square-rooted (clamped at zero).
pub fn rms_interval(errors: &[f64]) -> Option<Interval> {
    let squares: Vec<f64> = errors.iter().map(|e| e * e).collect();
    let m = mean_interval(&squares)?;
    let root = |v: f64| v.max(0.0).sqrt();
    Some(Interval {
        value: rms(errors),
        low: root(m.low),
        high: root(m.high),
        lower: root(m.lower),
        upper: root(m.upper),
    })
}

/// The share `k / n` with Clopper–Pearson (exact binomial) intervals.
pub fn proportion_interval(k: usize, n: usize) -> Option<Interval> {
    if n == 0 || k > n {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let quantile = |p: f64, a: f64, b: f64| {
        Beta::new(a, b)
            .expect("positive shape parameters")
            .inverse_cdf(p)
    };
    let lower_at = |alpha: f64| {
        if k == 0.0 {
            0.0
        } else {
            quantile(alpha, k, n - k + 1.0)
        }
    };
    let upper_at = |alpha: f64| {
        if k == n {
            1.0
        } else {
            quantile(1.0 - alpha, k + 1.0, n - k)
        }
    };
    Some(Interval {
        value: k / n,
        low: lower_at(0.025),
        high: upper_at(0.025),
        lower: lower_at(0.05),
        upper: upper_at(0.05),
    })
}

/// Holm's step-down adjustment of `p` (in the input order).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0_f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Clopper–Pearson limits are where the binomial tail reaches α: for 1
    /// of 10 the lower limit solves `1 − (1 − L)^10 = α` (closed form) and
    /// the upper `(1 − U)^10 + 10 U (1 − U)^9 = α`, solved here by bisection
    /// in plain Python: 0.0025285785 (α = 0.025), 0.4450161170 (0.025),
    /// 0.3941633024 (0.05); for 0 of 10, `(1 − U)^10 = 0.025` gives
    /// 0.3084971078.
    #[test]
    fn clopper_pearson_matches_scipy() {
        let i = proportion_interval(1, 10).unwrap();
        assert!((i.low - 0.002528578).abs() < 1e-8, "{i:?}");
        assert!((i.high - 0.445016117).abs() < 1e-8, "{i:?}");
        assert!((i.upper - 0.3941633024).abs() < 1e-8, "{i:?}");
        assert!((i.lower - 0.0051161969).abs() < 1e-8, "{i:?}");
        let none = proportion_interval(0, 10).unwrap();
        assert_eq!(none.low, 0.0);
        assert!((none.high - 0.3084971078).abs() < 1e-8, "{none:?}");
        assert!(proportion_interval(1, 0).is_none());
    }

    #[test]
    fn rms_interval_holds_the_rms() {
        let e = [3.0, -4.0, 5.0, -2.0, 4.5];
        let i = rms_interval(&e).unwrap();
        assert!((i.value - rms(&e)).abs() < 1e-12);
        assert!(i.low < i.value && i.value < i.high);
        assert!(i.low <= i.lower && i.upper <= i.high);
    }

    /// Student's sleep data (Cushny and Peebles 1905, analysed by "Student"
    /// 1908), as R ships it in `datasets::sleep`: extra hours of sleep under
    /// two drugs. R's documented example `t.test(extra ~ group, data =
    /// sleep)` prints t = -1.8608, df = 17.776, p-value = 0.07939 (Welch),
    /// and with `var.equal = TRUE` t = -1.8608, df = 18, p-value = 0.07919;
    /// `t.test(sleep$extra[1:10])` prints the 95 % interval -0.5297804 to
    /// 2.0297804. The digits beyond R's print come from SciPy 1.17.1
    /// (`scipy.stats.ttest_ind`, `scipy.stats.t.ppf`) on the same data.
    const DRUG_1: [f64; 10] = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0];
    const DRUG_2: [f64; 10] = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4];

    #[test]
    fn welch_matches_the_sleep_example() {
        let w = welch_t(&DRUG_1, &DRUG_2);
        assert!((w.t - -1.860_813_467_486_852_6).abs() < 1e-9, "{w:?}");
        assert!((w.df - 17.776_473_516_178_488).abs() < 1e-9, "{w:?}");
        assert!((w.p - 0.079_394_140_187_358_3).abs() < 1e-6, "{w:?}");
    }

    #[test]
    fn student_matches_the_sleep_example() {
        let s = student_t(&DRUG_1, &DRUG_2);
        assert!((s.t - -1.860_813_467_486_852_4).abs() < 1e-9, "{s:?}");
        assert_eq!(s.df, 18.0);
        assert!((s.p - 0.079_186_714_215_938_22).abs() < 1e-6, "{s:?}");
    }

    #[test]
    fn confidence_interval_matches_the_sleep_example() {
        let d = describe(&DRUG_1);
        assert!((d.mean - 0.75).abs() < 1e-12);
        assert!((d.sd - 1.789_009_657_759_162_3).abs() < 1e-12);
        assert!(
            (d.mean - d.ci95 - -0.529_780_413_526_231_8).abs() < 1e-7,
            "{d:?}"
        );
        assert!(
            (d.mean + d.ci95 - 2.029_780_413_526_231_6).abs() < 1e-7,
            "{d:?}"
        );
    }

    #[test]
    fn holm_matches_rs_p_adjust_example() {
        // R: p.adjust(c(0.01, 0.04, 0.03, 0.005), "holm") = 0.03 0.06 0.06 0.02
        let h = holm(&[0.01, 0.04, 0.03, 0.005]);
        for (got, want) in h.iter().zip([0.03, 0.06, 0.06, 0.02]) {
            assert!((got - want).abs() < 1e-12, "{h:?}");
        }
    }

    #[test]
    fn rms_is_table_ones_definition() {
        assert!((rms(&[3.0, -4.0]) - (12.5f64).sqrt()).abs() < 1e-12);
    }
}
