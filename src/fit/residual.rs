//! What is left after a fit: errors overall and per phase, whether the residual is
//! structured (sign runs, lag-1 autocorrelation, its slowest cosine modes) and where it
//! concentrates; and how well
//! the parameters are determined (singular values of the Jacobian, ridges).

use super::optimise::{FitResult, Objective};
use super::params::{ParamSpec, Scale};
use nalgebra::DMatrix;

/// Time windows of the measured curve [min]: recoil up to its peak, early closure, late
/// closure.
pub const PHASES: [(&str, f64, f64); 3] = [
    ("recoil 0–6 min", 0.0, 6.0),
    ("early closure 6–30 min", 6.0, 30.0),
    ("late closure 30–60 min", 30.0, 60.0),
];

/// Whether a frame at `t_min` belongs to the phase (a, b] [min]: a frame on a border
/// belongs to the phase it ends.
pub fn in_phase(t_min: f64, a: f64, b: f64) -> bool {
    t_min > a + 1e-9 && t_min <= b + 1e-9
}

/// Errors of one phase, in % of A(t_ab).
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseError {
    pub name: String,
    pub rms_percent: f64,
    pub max_percent: f64,
    /// Share of χ² in this phase.
    pub chi2_share: f64,
    /// Mean signed error (model − data) [%]: the direction of the misfit.
    pub bias_percent: f64,
    /// Frames in this phase; the figures above mean nothing when it is 0.
    pub frames: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ResidualStats {
    /// Times [min] and model − data [% of A(t_ab)] of the fitted frames.
    pub times_min: Vec<f64>,
    pub error_percent: Vec<f64>,
    pub rms_percent: f64,
    pub max_percent: f64,
    pub chi2: f64,
    pub n: usize,
    /// Fitted parameters, for the degrees of freedom.
    pub k: usize,
    pub phases: Vec<PhaseError>,
    /// Sign runs and their expectation and z-score under independent signs
    /// (see [`runs_test`]). Few runs (z ≪ 0) mean a structured residual.
    pub runs: usize,
    pub runs_expected: f64,
    pub runs_z: f64,
    /// P(this few runs or fewer) under independent signs, exact ([`runs_lower_tail`]):
    /// what the test decides on (z is the normal approximation, for reading).
    pub runs_p: f64,
    /// Lag-1 autocorrelation of the weighted residual.
    pub lag1: f64,
    /// χ² of the weighted residual in its [`SLOW_MODES`] slowest cosine modes
    /// ([`slow_modes_chi2`]): at most χ²(SLOW_MODES) for a noise residual.
    pub slow_chi2: f64,
}

/// Cosine modes (0 to 5: a level and five waves, the fastest with a half-period of a
/// sixth of the window) in which [`slow_modes_chi2`] looks for a smooth signature.
pub const SLOW_MODES: usize = 6;

/// The 1 % point of χ² with [`SLOW_MODES`] = 6 degrees of freedom.
pub const SLOW_CHI2_99: f64 = 16.812;

impl ResidualStats {
    /// A residual that independent noise of the stated σ would rarely give: too few
    /// sign runs or a strong lag-1 correlation (both at about the 1 % level), χ² more
    /// than 3 standard deviations above its expectation n − k, or a χ² in the slowest
    /// cosine modes beyond their 1 % point (session 7: the runs and lag-1 tests miss a
    /// smooth signature spread thinly over many frames, docs/DATA_LOOP.md).
    pub fn structured(&self) -> bool {
        self.structured_by_runs_lag_or_chi2() || self.slow_chi2 > SLOW_CHI2_99
    }

    /// The tests of [`Self::structured`] before session 7 (sign runs, lag-1, χ²), for
    /// measuring what the slow-mode test adds.
    pub fn structured_by_runs_lag_or_chi2(&self) -> bool {
        let dof = (self.n as f64 - self.k as f64).max(1.0);
        self.runs_p < RUNS_ALPHA || self.lag1 > 0.5 || self.chi2 > dof + 3.0 * (2.0 * dof).sqrt()
    }
}

pub fn analyse(obj: &Objective, fit: &FitResult) -> ResidualStats {
    let e = &fit.best;
    let times_min: Vec<f64> = obj.data.times_s[1..].iter().map(|t| t / 60.0).collect();
    let error_percent: Vec<f64> = (1..obj.data.len())
        .map(|i| match e.prediction[i] {
            Some(p) => 100.0 * (p - obj.data.values[i]),
            None => f64::NAN,
        })
        .collect();
    describe(times_min, error_percent, &e.residuals, fit.specs.len())
}

/// The statistics of a residual: `error_percent` (model − data, % of A(t_ab)) and the
/// weighted `residuals` at `times_min`, of a fit with `k` parameters.
pub fn describe(
    times_min: Vec<f64>,
    error_percent: Vec<f64>,
    residuals: &[f64],
    k: usize,
) -> ResidualStats {
    let n = residuals.len();
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect::<Vec<_>>()
    };
    let rms = |v: &[f64]| {
        let f = finite(v);
        (f.iter().map(|x| x * x).sum::<f64>() / f.len().max(1) as f64).sqrt()
    };
    let maxabs = |v: &[f64]| {
        if v.iter().any(|x| !x.is_finite()) {
            return f64::INFINITY;
        }
        v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    };
    let chi2: f64 = residuals.iter().map(|r| r * r).sum();
    let phases = PHASES
        .iter()
        .map(|&(name, a, b)| {
            let idx: Vec<usize> = (0..n).filter(|&i| in_phase(times_min[i], a, b)).collect();
            let errs: Vec<f64> = idx.iter().map(|&i| error_percent[i]).collect();
            let c: f64 = idx.iter().map(|&i| residuals[i].powi(2)).sum();
            let f = finite(&errs);
            PhaseError {
                name: name.into(),
                rms_percent: rms(&errs),
                max_percent: maxabs(&errs),
                chi2_share: if chi2 > 0.0 { c / chi2 } else { 0.0 },
                bias_percent: f.iter().sum::<f64>() / f.len().max(1) as f64,
                frames: idx.len(),
            }
        })
        .collect();
    let (runs, runs_expected, runs_z) = runs_test(residuals);
    let signs = residuals.iter().filter(|x| **x != 0.0).count();
    ResidualStats {
        rms_percent: rms(&error_percent),
        max_percent: maxabs(&error_percent),
        times_min,
        error_percent,
        chi2,
        n,
        k,
        phases,
        runs,
        runs_expected,
        runs_z,
        runs_p: runs_lower_tail(runs, signs),
        lag1: lag1(residuals),
        slow_chi2: slow_modes_chi2(residuals),
    }
}

/// The weighted residual's χ² in its [`SLOW_MODES`] slowest modes of the orthonormal
/// cosine basis over the frames (DCT-II: mode j is √(c_j/n)·cos(πj(i + ½)/n), c_0 = 1,
/// else 2). Under independent unit noise each mode's coefficient is N(0, 1), so this is
/// χ² with SLOW_MODES degrees of freedom (a fit's own parameters absorb part of the slow
/// modes, which makes it smaller: the test is conservative). A smooth misfit puts most
/// of its χ² into few such modes, where the runs and lag-1 tests see it only when it is
/// large on every frame.
pub fn slow_modes_chi2(r: &[f64]) -> f64 {
    let n = r.len();
    if n <= SLOW_MODES {
        return 0.0;
    }
    let nf = n as f64;
    (0..SLOW_MODES)
        .map(|j| {
            let c = if j == 0 { 1.0 } else { 2.0 };
            let coef: f64 = r
                .iter()
                .enumerate()
                .map(|(i, x)| x * (std::f64::consts::PI * j as f64 * (i as f64 + 0.5) / nf).cos())
                .sum();
            c / nf * coef * coef
        })
        .sum()
}

/// Runs test of the signs (zeros dropped): (runs, expected, z). Under independent signs
/// with probability ½ each, runs − 1 is binomial(m − 1, ½) for m signs, so the mean is
/// (m + 1)/2 and the variance (m − 1)/4. (The Wald–Wolfowitz form conditions on the
/// numbers of each sign and has no z when all agree, the most structured case of all;
/// this one is finite for every m ≥ 2 and gives z = −√(m − 1) there.)
pub fn runs_test(r: &[f64]) -> (usize, f64, f64) {
    let s: Vec<bool> = r.iter().filter(|x| **x != 0.0).map(|x| *x > 0.0).collect();
    if s.len() < 2 {
        return (s.len(), s.len() as f64, 0.0);
    }
    let runs = 1 + s.windows(2).filter(|w| w[0] != w[1]).count();
    let m = s.len() as f64;
    let mean = (m + 1.0) / 2.0;
    let sd = ((m - 1.0) / 4.0).sqrt();
    (runs, mean, (runs as f64 - mean) / sd)
}

/// Level of the sign-runs test: a residual has too few runs when the exact probability of
/// so few or fewer under independent signs is below 1 %.
pub const RUNS_ALPHA: f64 = 0.01;

/// P(R ≤ `runs`) for the sign runs R of `m` independent signs of probability ½ each:
/// R − 1 is binomial(m − 1, ½), summed exactly (in logarithms, so any m). Until session
/// 9 the test compared the normal approximation's z with −2.33; R is discrete, and at
/// m = 40 the z of 13 runs is −2.40 while P(R ≤ 13) is 1.19 %: the test called a
/// residual structured at "1 %" that noise gives in 1.2 % of draws, and the runs test's
/// rate on noise was 1.2 % instead of at most 1 % (docs/DATA_LOOP.md, session 10).
pub fn runs_lower_tail(runs: usize, m: usize) -> f64 {
    if m < 2 || runs >= m {
        return 1.0;
    }
    let n = (m - 1) as f64;
    let ln_half_n = -n * std::f64::consts::LN_2;
    // ln C(n, i) by the running product C(n, i) = C(n, i − 1)·(n − i + 1)/i.
    let mut ln_c = 0.0;
    let mut terms = vec![ln_half_n];
    for i in 1..runs {
        ln_c += ((n - i as f64 + 1.0) / i as f64).ln();
        terms.push(ln_c + ln_half_n);
    }
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (top.exp() * terms.iter().map(|t| (t - top).exp()).sum::<f64>()).min(1.0)
}

/// Lag-1 autocorrelation about zero (the residual of a good fit has mean ≈ 0, and a
/// nonzero mean is itself structure that this should count).
pub fn lag1(r: &[f64]) -> f64 {
    let den: f64 = r.iter().map(|x| x * x).sum();
    if den == 0.0 || r.len() < 2 {
        return 0.0;
    }
    r.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / den
}

/// How well a fit determines its parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Identifiability {
    /// Singular values of the weighted Jacobian in u (ln value for scale parameters),
    /// largest first: a change of 1/s in u along its vector changes χ² by about 1.
    pub singular_values: Vec<f64>,
    /// Right singular vectors, same order, one entry per parameter.
    pub directions: Vec<Vec<f64>>,
    /// 1σ uncertainty of each u from (JᵀJ)⁻¹ (pseudo-inverse over the determined
    /// directions; infinite along a ridge).
    pub sigma_u: Vec<f64>,
    /// The combinations the data do not determine (singular value below 1: moving by a
    /// unit in u, i.e. a factor e, changes χ² by less than 1).
    pub ridges: Vec<String>,
    /// The well-determined combinations, as products of powers.
    pub determined: Vec<String>,
}

pub fn identifiability(fit: &FitResult) -> Identifiability {
    let j: &DMatrix<f64> = &fit.jacobian_u;
    let svd = j.clone().svd(false, true);
    let vt = svd.v_t.expect("requested V");
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv: Vec<f64> = order.iter().map(|&k| svd.singular_values[k]).collect();
    let dirs: Vec<Vec<f64>> = order
        .iter()
        .map(|&k| vt.row(k).iter().copied().collect())
        .collect();
    let np = fit.specs.len();
    let sigma_u = (0..np)
        .map(|p| {
            let v: f64 = sv
                .iter()
                .zip(&dirs)
                .map(|(&s, d)| {
                    if s < 1e-8 {
                        if d[p].abs() > 1e-3 {
                            f64::INFINITY
                        } else {
                            0.0
                        }
                    } else {
                        (d[p] / s).powi(2)
                    }
                })
                .sum();
            v.sqrt()
        })
        .collect();
    let mut ridges = Vec::new();
    let mut determined = Vec::new();
    for (s, d) in sv.iter().zip(&dirs) {
        let text = combination(&fit.specs, d);
        if *s < 1.0 {
            ridges.push(format!("{text} (singular value {s:.2e})"));
        } else {
            determined.push(format!("{text} (singular value {s:.2e})"));
        }
    }
    Identifiability {
        singular_values: sv,
        directions: dirs,
        sigma_u,
        ridges,
        determined,
    }
}

/// A direction in u as a readable combination: `k_v^0.71 · gamma_v^-0.70` for scale
/// parameters (a ratio when the powers are opposite), `+0.3·delta` for linear ones;
/// entries below 0.15 are left out.
pub fn combination(specs: &[ParamSpec], d: &[f64]) -> String {
    // Sign convention: the largest entry positive, so that the text is unique.
    let big = d
        .iter()
        .fold(0.0f64, |m, &x| if x.abs() > m.abs() { x } else { m });
    let sgn = if big < 0.0 { -1.0 } else { 1.0 };
    let parts: Vec<String> = specs
        .iter()
        .zip(d)
        .filter(|(_, &x)| x.abs() >= 0.15)
        .map(|(s, &x)| {
            let name = s.key.rsplit('.').next().unwrap_or(&s.key);
            match s.scale {
                Scale::Log => format!("{name}^{:+.2}", sgn * x),
                Scale::Linear | Scale::Magnitude { .. } => format!("{:+.2}·{name}", sgn * x),
            }
        })
        .collect();
    parts.join(" · ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_test_separates_structure_from_alternation() {
        let block = [1.0, 2.0, 1.0, 1.0, 2.0, -1.0, -2.0, -1.0, -1.0, -3.0];
        let (runs, _, z) = runs_test(&block);
        assert_eq!(runs, 2);
        assert!(z < -2.0, "{z}");
        let alt: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let (runs, _, z) = runs_test(&alt);
        assert_eq!(runs, 10);
        assert!(z > 2.0);
        assert!(lag1(&alt) < -0.8 && lag1(&block) > 0.4);
        // All of one sign: finite and the most negative z of its length.
        let (runs, _, z) = runs_test(&[1.0; 10]);
        assert_eq!(runs, 1);
        assert!((z + 3.0).abs() < 1e-12, "{z}");
    }

    /// The exact tail against every one of the 2¹² sign sequences of 12 frames.
    #[test]
    fn the_runs_tail_is_exact() {
        let m = 12;
        let mut count = vec![0usize; m + 1];
        for bits in 0u32..(1 << m) {
            let r: Vec<f64> = (0..m)
                .map(|i| if bits >> i & 1 == 1 { 1.0 } else { -1.0 })
                .collect();
            count[runs_test(&r).0] += 1;
        }
        let mut below = 0;
        for (runs, c) in count.iter().enumerate().skip(1) {
            below += c;
            let want = below as f64 / f64::from(1u32 << m);
            let got = runs_lower_tail(runs, m);
            assert!(
                (got - want).abs() < 1e-12,
                "{runs} runs: {got} against {want}"
            );
        }
        // Session 9's case: 13 runs of 40 signs is not beyond 1 % (z −2.40 said it was).
        let p = runs_lower_tail(13, 40);
        assert!(
            p > RUNS_ALPHA && runs_lower_tail(12, 40) < RUNS_ALPHA,
            "{p}"
        );
        // Any length: binomial(1999, ½) is symmetric, so P(R − 1 ≤ 999) = ½.
        assert!((runs_lower_tail(1000, 2000) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn slow_modes_see_a_thin_smooth_signature_and_not_noise() {
        use crate::fit::bootstrap::Gaussian;
        let n = 40;
        let mut g = Gaussian::new(17);
        let noise = |g: &mut Gaussian| (0..n).map(|_| g.sample()).collect::<Vec<f64>>();
        // The basis is orthonormal: a slow mode of unit norm has χ² 1 in it, a mode
        // beyond the slow ones none.
        let mode = |j: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let phase = std::f64::consts::PI * j * (i as f64 + 0.5) / n as f64;
                    (2.0 / n as f64).sqrt() * phase.cos()
                })
                .collect()
        };
        assert!((slow_modes_chi2(&mode(3.0)) - 1.0).abs() < 1e-12);
        assert!(slow_modes_chi2(&mode(9.0)) < 1e-20);
        let level = vec![0.5; n];
        assert!((slow_modes_chi2(&level) - 0.25 * n as f64).abs() < 1e-12);
        // Noise: χ²₆, beyond its 1 % point in about 1 % of draws.
        let reps = 4000;
        let beyond = (0..reps)
            .filter(|_| slow_modes_chi2(&noise(&mut g)) > SLOW_CHI2_99)
            .count() as f64
            / reps as f64;
        assert!((beyond - 0.01).abs() < 0.006, "{beyond}");
        // A smooth signature of χ² 30 (0.87 σ a frame), buried in noise: the runs and
        // lag-1 tests call it noise most of the time, the slow modes see it.
        let bump: Vec<f64> = (0..n)
            .map(|i| (std::f64::consts::PI * i as f64 / (n - 1) as f64).sin() - 0.6)
            .collect();
        let scale = (30.0 / bump.iter().map(|x| x * x).sum::<f64>()).sqrt();
        let (mut old, mut new) = (0, 0);
        for _ in 0..reps {
            let r: Vec<f64> = bump
                .iter()
                .zip(noise(&mut g))
                .map(|(b, e)| scale * b + e)
                .collect();
            let st = describe((0..n).map(|i| i as f64).collect(), r.clone(), &r, 0);
            old += usize::from(st.structured_by_runs_lag_or_chi2());
            new += usize::from(st.structured());
        }
        let (old, new) = (old as f64 / reps as f64, new as f64 / reps as f64);
        assert!(new > 0.9 && new > old + 0.2, "old {old}, new {new}");
    }

    /// The price of asking a claimed effect to leave an unstructured residual: noise
    /// alone over 40 frames is called structured in the union of the four tests' rates
    /// (session 9: 3.1 %, with the runs test at 1.1 %; session 10, the runs test exact:
    /// its rate is its exact size, 0.47 % at 40 frames), and a fit's residual (noise with
    /// three smooth directions projected out: the χ² and slow-mode tests then rarely fire)
    /// less often. The true effect's refit says `Improves` in about that share of draws
    /// whatever its magnitude (docs/DATA_LOOP.md, sessions 9–10).
    #[test]
    fn noise_is_called_structured_at_the_tests_stated_rates() {
        use crate::fit::bootstrap::Gaussian;
        use nalgebra::DVector;
        let (n, reps) = (40, 20000);
        let mut g = Gaussian::new(23);
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        // Level, trend and an early decay: directions a fit of A(t) absorbs.
        let j = DMatrix::from_fn(n, 3, |i, c| match c {
            0 => 1.0,
            1 => i as f64 / n as f64,
            _ => (-(i as f64) / 6.0).exp(),
        });
        let q = j.qr().q();
        let (mut raw, mut runs_alone, mut by_runs, mut fitted) = (0, 0, 0, 0);
        for _ in 0..reps {
            let e = DVector::from_fn(n, |_, _| g.sample());
            let st = describe(t.clone(), e.as_slice().to_vec(), e.as_slice(), 3);
            raw += usize::from(st.structured());
            let others = st.lag1 > 0.5 || st.slow_chi2 > SLOW_CHI2_99 || {
                let dof = (n - 3) as f64;
                st.chi2 > dof + 3.0 * (2.0 * dof).sqrt()
            };
            runs_alone += usize::from(st.structured() && !others);
            by_runs += usize::from(st.runs_p < RUNS_ALPHA);
            let r = &e - &q * (q.transpose() * &e);
            let sf = describe(t.clone(), r.as_slice().to_vec(), r.as_slice(), 3);
            fitted += usize::from(sf.structured());
        }
        let rate = |k: usize| k as f64 / reps as f64;
        let (raw, runs_alone, fitted) = (rate(raw), rate(runs_alone), rate(fitted));
        let by_runs = rate(by_runs);
        // The runs test's exact size at 40 signs: the largest tail below its level.
        let size = (1..n)
            .map(|r| runs_lower_tail(r, n))
            .take_while(|&p| p < RUNS_ALPHA)
            .last()
            .unwrap();
        eprintln!(
            "structured: noise {raw} (runs test {by_runs}, its size {size:.4}; alone \
             {runs_alone}), fitted {fitted}"
        );
        let se = (size * (1.0 - size) / reps as f64).sqrt();
        assert!(
            size <= RUNS_ALPHA && (by_runs - size).abs() < 4.0 * se,
            "{by_runs} {size}"
        );
        assert!(fitted < raw && raw < 0.03, "noise {raw}, fitted {fitted}");
    }
}
