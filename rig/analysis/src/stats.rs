//! The statistics the paper uses: mean, standard deviation, standard error
//! and a 95 % confidence interval from Student's t distribution; the RMS
//! error of Table I; Student's (pooled) and Welch's two-sample t-tests with
//! two-sided p-values; and Holm's correction for testing every pair of leg
//! frequencies. Distributions come from `statrs`.

use statrs::distribution::{ContinuousCDF, StudentsT};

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
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df)
        .expect("positive degrees of freedom")
        .inverse_cdf(p)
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

fn two_sided(t: f64, df: f64) -> f64 {
    let dist = StudentsT::new(0.0, 1.0, df).expect("positive degrees of freedom");
    2.0 * dist.cdf(-t.abs())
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
