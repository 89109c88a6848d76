//! Statistics of the Monte Carlo stage: the distribution of W of each
//! parameter set over sampled running conditions and tracks.
//!
//! Every set ran at the same samples (common random numbers), so the sets
//! are compared pairwise, sample by sample. Per set:
//! - the mean of W with a percentile-bootstrap interval (seeded, so the
//!   report is reproducible);
//! - the 95th percentile, the order statistic `W_(⌈0.95 n⌉)`, with the
//!   distribution-free order-statistic interval `[W_(l), W_(u)]`: the
//!   ranks `l < u` are the binomial `Bin(n, 0.95)` quantiles at `α/2` and
//!   `1 − α/2`, so `P(W_(l) ≤ ξ₀.₉₅ ≤ W_(u)) ≥ 1 − α` for any continuous
//!   distribution;
//! - `P(W > limit)` with the Wilson score interval
//!   `(p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)`;
//! - against the initial suspension: the mean of the paired differences
//!   `W_cand,i − W_init,i` with its bootstrap interval, and the share of
//!   samples where the candidate rides better.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::AnalysisError;

/// Confidence level of every interval of the stage.
pub const CONFIDENCE: f64 = 0.95;

/// The standard normal quantile at `1 − (1 − CONFIDENCE)/2`.
const Z: f64 = 1.959_963_984_540_054;

/// A two-sided confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl Interval {
    /// Whether `value` lies inside (bounds included).
    pub fn contains(&self, value: f64) -> bool {
        self.low <= value && value <= self.high
    }
}

/// A candidate against the initial suspension, sample by sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// Mean of `W_candidate − W_initial` (negative: the candidate rides better).
    pub mean_difference: f64,
    /// Its bootstrap interval.
    pub mean_difference_ci: Interval,
    /// Share of samples where the candidate's W is lower.
    pub share_better: f64,
}

/// The distribution of W of one parameter set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetStatistics {
    /// "initial" or the candidate's name.
    pub name: String,
    /// Samples.
    pub runs: usize,
    /// Mean W.
    pub mean_w: f64,
    /// Bootstrap interval of the mean.
    pub mean_w_ci: Interval,
    /// 95th percentile of W.
    pub p95_w: f64,
    /// Order-statistic interval of the 95th percentile.
    pub p95_w_ci: Interval,
    /// Samples with W above the limit.
    pub exceedances: usize,
    /// Share of samples with W above the limit.
    pub p_exceed: f64,
    /// Wilson interval of that share.
    pub p_exceed_ci: Interval,
    /// Against the initial suspension (`None` for the initial itself).
    pub vs_initial: Option<PairedDifference>,
    /// W of every sample, in sample order.
    pub w: Vec<f64>,
}

/// The stage's results (`results.json`, `montecarlo`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloResults {
    /// The W limit of `P(W > limit)`.
    pub limit_w: f64,
    /// Confidence level of every interval.
    pub confidence: f64,
    /// Bootstrap resamples behind the mean intervals.
    pub bootstrap_resamples: usize,
    /// Samples left out because some set's run of them failed.
    pub samples_dropped: usize,
    /// The initial suspension first, then the candidates in decision order.
    pub sets: Vec<SetStatistics>,
    /// Candidate names by Taguchi's predicted S/N, best first.
    pub taguchi_ranking: Vec<String>,
    /// Candidate names by Monte Carlo mean W, best (lowest) first.
    pub mean_ranking: Vec<String>,
    /// Candidate names by Monte Carlo 95th percentile, best first.
    pub p95_ranking: Vec<String>,
}

impl MonteCarloResults {
    /// Whether the Monte Carlo mean orders the candidates as Taguchi's S/N did.
    pub fn mean_ranking_holds(&self) -> bool {
        self.mean_ranking == self.taguchi_ranking
    }

    /// Whether the Monte Carlo 95th percentile orders them as S/N did.
    pub fn p95_ranking_holds(&self) -> bool {
        self.p95_ranking == self.taguchi_ranking
    }
}

fn check_sample(what: &'static str, values: &[f64]) -> Result<(), AnalysisError> {
    if values.len() < 2 {
        return Err(AnalysisError::Empty { what });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite { what, index });
    }
    Ok(())
}

/// The Wilson score interval of `successes` out of `trials`.
pub fn wilson_interval(successes: usize, trials: usize) -> Interval {
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = Z * Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    Interval {
        low: (centre - half).max(0.0),
        high: (centre + half).min(1.0),
    }
}

/// `P(Bin(n, p) ≤ k)` for every `k` in `0..=n`, summed from the pmf in
/// log space (exact enough for n in the hundreds of thousands).
fn binomial_cdf(n: usize, p: f64) -> Vec<f64> {
    let (ln_p, ln_q) = (p.ln(), (1.0 - p).ln());
    let mut ln_choose = 0.0_f64;
    let mut cdf = Vec::with_capacity(n + 1);
    let mut sum = 0.0;
    for k in 0..=n {
        if k > 0 {
            ln_choose += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        sum += (ln_choose + k as f64 * ln_p + (n - k) as f64 * ln_q).exp();
        cdf.push(sum.min(1.0));
    }
    cdf
}

/// The 1-based ranks `(l, u)` of the order-statistic interval of the
/// `p`-quantile from `n` samples: `l` the largest rank with
/// `P(Bin ≤ l − 1) ≤ α/2`, `u` the smallest with `P(Bin ≤ u − 1) ≥ 1 − α/2`,
/// each clamped to `1..=n` (a sample too small for the level then gives an
/// interval to the extreme sample).
pub fn quantile_ci_ranks(n: usize, p: f64) -> (usize, usize) {
    let alpha = 1.0 - CONFIDENCE;
    let cdf = binomial_cdf(n, p);
    // cdf[k] = P(Bin ≤ k); the quantile lies below W_(r) when Bin ≤ r − 1.
    let l = (1..=n)
        .rev()
        .find(|&r| cdf[r - 1] <= alpha / 2.0)
        .unwrap_or(1);
    let u = (1..=n)
        .find(|&r| cdf[r - 1] >= 1.0 - alpha / 2.0)
        .unwrap_or(n);
    (l, u)
}

/// The `p`-quantile of sorted samples as the order statistic `x_(⌈p n⌉)`.
pub fn quantile_of_sorted(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The mean of `values` and its percentile-bootstrap interval from
/// `resamples` resamples drawn with a generator seeded by `seed`.
pub fn bootstrap_mean(values: &[f64], resamples: usize, seed: u64) -> (f64, Interval) {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = 1.0 - CONFIDENCE;
    (
        mean,
        Interval {
            low: quantile_of_sorted(&means, alpha / 2.0),
            high: quantile_of_sorted(&means, 1.0 - alpha / 2.0),
        },
    )
}

/// The statistics of one set's W samples.
pub fn set_statistics(
    name: &str,
    w: &[f64],
    initial: Option<&[f64]>,
    limit_w: f64,
    resamples: usize,
    seed: u64,
) -> Result<SetStatistics, AnalysisError> {
    check_sample("Monte Carlo W", w)?;
    let mut sorted = w.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (mean_w, mean_w_ci) = bootstrap_mean(w, resamples, seed);
    let (l, u) = quantile_ci_ranks(w.len(), 0.95);
    let exceedances = w.iter().filter(|&&value| value > limit_w).count();
    let vs_initial = match initial {
        None => None,
        Some(initial) => {
            if initial.len() != w.len() {
                return Err(AnalysisError::LengthMismatch {
                    what: "Monte Carlo samples of a candidate and of the initial suspension",
                    expected: initial.len(),
                    got: w.len(),
                });
            }
            let differences: Vec<f64> = w.iter().zip(initial).map(|(c, i)| c - i).collect();
            // Another stream than the set's own, so the two intervals are
            // not built from the same resampling indices by construction.
            let (mean_difference, mean_difference_ci) =
                bootstrap_mean(&differences, resamples, seed ^ 0x9e37_79b9_7f4a_7c15);
            Some(PairedDifference {
                mean_difference,
                mean_difference_ci,
                share_better: differences.iter().filter(|&&d| d < 0.0).count() as f64
                    / differences.len() as f64,
            })
        }
    };
    Ok(SetStatistics {
        name: name.to_owned(),
        runs: w.len(),
        mean_w,
        mean_w_ci,
        p95_w: quantile_of_sorted(&sorted, 0.95),
        p95_w_ci: Interval {
            low: sorted[l - 1],
            high: sorted[u - 1],
        },
        exceedances,
        p_exceed: exceedances as f64 / w.len() as f64,
        p_exceed_ci: wilson_interval(exceedances, w.len()),
        vs_initial,
        w: w.to_vec(),
    })
}

/// Names ordered by `key`, smallest first (ties keep their given order).
fn ranked(names: &[String], key: &[f64]) -> Vec<String> {
    let mut order: Vec<usize> = (0..names.len()).collect();
    order.sort_by(|&a, &b| key[a].total_cmp(&key[b]));
    order.into_iter().map(|k| names[k].clone()).collect()
}

/// The whole stage: `sets[0]` is the initial suspension's samples,
/// `sets[1..]` the candidates' (named by `candidates`, with Taguchi's
/// predicted S/N in `predicted_sn`), sample `i` the same condition in each.
pub fn analyse(
    initial: &[f64],
    candidates: &[(String, f64, Vec<f64>)],
    limit_w: f64,
    resamples: usize,
    seed: u64,
) -> Result<MonteCarloResults, AnalysisError> {
    let mut sets = vec![set_statistics(
        "initial", initial, None, limit_w, resamples, seed,
    )?];
    for (k, (name, _, w)) in candidates.iter().enumerate() {
        sets.push(set_statistics(
            name,
            w,
            Some(initial),
            limit_w,
            resamples,
            seed.wrapping_add(k as u64 + 1),
        )?);
    }
    let names: Vec<String> = candidates.iter().map(|(name, _, _)| name.clone()).collect();
    let negative_sn: Vec<f64> = candidates.iter().map(|(_, sn, _)| -sn).collect();
    let means: Vec<f64> = sets[1..].iter().map(|s| s.mean_w).collect();
    let p95s: Vec<f64> = sets[1..].iter().map(|s| s.p95_w).collect();
    Ok(MonteCarloResults {
        limit_w,
        confidence: CONFIDENCE,
        bootstrap_resamples: resamples,
        samples_dropped: 0,
        taguchi_ranking: ranked(&names, &negative_sn),
        mean_ranking: ranked(&names, &means),
        p95_ranking: ranked(&names, &p95s),
        sets,
    })
}

/// Steps of the distribution figure per set, at most: a figure a few
/// hundred pixels high cannot show finer steps, and a Monte Carlo stage of
/// 25,000 runs a set would otherwise draw 50,000 points a line.
pub const ECDF_MAX_STEPS: usize = 1000;

/// The empirical distribution function of `w` as a step line, with at most
/// `max_steps` steps: points `(w_(i), y_prev)` and `(w_(i), i/n)` at every
/// order statistic when there are no more than `max_steps` samples, else at
/// every ⌈n/max_steps⌉-th or so (the last one always). Every point lies on
/// the exact function, and the line is never more than `1/max_steps + 1/n`
/// below it.
pub fn ecdf_steps(w: &[f64], max_steps: usize) -> (Vec<f64>, Vec<f64>) {
    let mut sorted = w.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let steps = n.min(max_steps.max(1));
    let mut x = Vec::with_capacity(2 * steps);
    let mut y = Vec::with_capacity(2 * steps);
    let mut below = 0.0;
    for step in 1..=steps {
        // The order statistic closing step `step` of `steps`: all of them
        // when `steps == n`.
        let rank = (step * n).div_ceil(steps);
        let value = sorted[rank - 1];
        let share = rank as f64 / n as f64;
        x.extend([value, value]);
        y.extend([below, share]);
        below = share;
    }
    (x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded sample of a known distribution: W = 1.5 + 0.2·N(0, 1)
    /// through Box–Muller.
    fn normal_sample(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                1.5 + 0.2 * (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect()
    }

    #[test]
    fn the_wilson_interval_matches_its_closed_form_and_stays_in_zero_one() {
        // 10 of 100: p̂ = 0.1; the textbook Wilson interval is [0.0552, 0.1744].
        let i = wilson_interval(10, 100);
        assert!(
            (i.low - 0.055_2).abs() < 5e-4 && (i.high - 0.174_4).abs() < 5e-4,
            "{i:?}"
        );
        // None of 250: the lower bound is 0, the upper z²/(n + z²).
        let none = wilson_interval(0, 250);
        assert!(none.low.abs() < 1e-15);
        assert!((none.high - Z * Z / (250.0 + Z * Z)).abs() < 1e-12);
        let all = wilson_interval(250, 250);
        assert!((all.high - 1.0).abs() < 1e-15);
        assert!((all.low - 250.0 / (250.0 + Z * Z)).abs() < 1e-12);
    }

    #[test]
    fn the_binomial_cdf_sums_to_one_and_matches_a_small_case() {
        let cdf = binomial_cdf(4, 0.5);
        let exact = [1.0, 5.0, 11.0, 15.0, 16.0].map(|c| c / 16.0);
        for (got, want) in cdf.iter().zip(exact) {
            assert!((got - want).abs() < 1e-12);
        }
        assert!((binomial_cdf(20_000, 0.95)[20_000] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn order_statistic_ranks_bracket_the_quantile_with_the_stated_coverage() {
        // Below 72 samples the upper rank is beyond the sample (1 − 0.95ⁿ
        // < 0.975) and clamps to the largest.
        assert_eq!(quantile_ci_ranks(60, 0.95).1, 60);
        for n in [72, 250, 1000, 20_000] {
            let (l, u) = quantile_ci_ranks(n, 0.95);
            let cdf = binomial_cdf(n, 0.95);
            let coverage = cdf[u - 1] - cdf[l - 1];
            assert!(l < u && u <= n, "n = {n}: ranks {l}, {u}");
            assert!(coverage >= CONFIDENCE, "n = {n}: coverage {coverage}");
            // Each tail holds at most α/2, and moving its rank inward
            // would put more than α/2 there.
            let half_alpha = (1.0 - CONFIDENCE) / 2.0;
            assert!(
                cdf[l - 1] <= half_alpha && cdf[l] > half_alpha,
                "n = {n}: l = {l}"
            );
            assert!(
                cdf[u - 1] >= 1.0 - half_alpha && cdf[u - 2] < 1.0 - half_alpha,
                "n = {n}: u = {u}"
            );
        }
    }

    #[test]
    fn intervals_cover_the_true_values_of_a_known_distribution() {
        // Over 200 samples of 400, each 95 % interval should miss about 10
        // times; more than 22 misses has probability below 1e-3.
        let true_p95 = 1.5 + 0.2 * 1.644_853_626_951_472;
        let mut misses = [0; 3];
        for trial in 0..200 {
            let w = normal_sample(400, trial);
            let s = set_statistics("x", &w, None, true_p95, 400, trial).expect("valid");
            misses[0] += usize::from(!s.mean_w_ci.contains(1.5));
            misses[1] += usize::from(!s.p95_w_ci.contains(true_p95));
            misses[2] += usize::from(!s.p_exceed_ci.contains(0.05));
        }
        assert!(misses.iter().all(|&m| m <= 22), "misses {misses:?}");
        assert!(
            misses.iter().any(|&m| m > 0),
            "intervals that never miss are too wide"
        );
    }

    #[test]
    fn a_paired_comparison_sees_a_shift_the_spread_would_hide() {
        let initial = normal_sample(250, 1);
        // A uniform 0.01 improvement, far below the 0.2 spread.
        let better: Vec<f64> = initial.iter().map(|w| w - 0.01).collect();
        let results = analyse(&initial, &[("b".into(), 1.0, better)], 2.5, 500, 3).expect("valid");
        let paired = results.sets[1].vs_initial.as_ref().expect("a candidate");
        assert!((paired.mean_difference + 0.01).abs() < 1e-12);
        assert!(paired.mean_difference_ci.high < 0.0);
        assert_eq!(paired.share_better, 1.0);
        // The sets' own mean intervals overlap: unpaired, the gain is unseen.
        assert!(results.sets[1].mean_w_ci.high > results.sets[0].mean_w_ci.low);
    }

    #[test]
    fn rankings_compare_taguchi_with_the_monte_carlo_measures() {
        let initial = normal_sample(100, 2);
        let shifted = |d: f64| initial.iter().map(|w| w + d).collect::<Vec<f64>>();
        let candidates = vec![
            ("a".to_owned(), 3.0, shifted(-0.1)),
            ("b".to_owned(), 2.0, shifted(-0.2)),
        ];
        let results = analyse(&initial, &candidates, 2.5, 200, 1).expect("valid");
        assert_eq!(results.taguchi_ranking, ["a", "b"]);
        assert_eq!(results.mean_ranking, ["b", "a"]);
        assert!(!results.mean_ranking_holds() && !results.p95_ranking_holds());
    }

    #[test]
    fn the_ecdf_steps_from_zero_to_one_through_every_sample() {
        let (x, y) = ecdf_steps(&[3.0, 1.0, 2.0], ECDF_MAX_STEPS);
        assert_eq!(x, [1.0, 1.0, 2.0, 2.0, 3.0, 3.0]);
        assert_eq!(y, [0.0, 1.0 / 3.0, 1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 1.0]);
    }

    #[test]
    fn a_thinned_ecdf_lies_on_the_exact_one_and_stays_within_a_step_of_it() {
        let w = normal_sample(25_013, 4);
        let max_steps = 1000;
        let (x, y) = ecdf_steps(&w, max_steps);
        assert_eq!(x.len(), 2 * max_steps);
        let n = w.len() as f64;
        // The exact function, counted directly.
        let exact = |at: f64| w.iter().filter(|&&v| v <= at).count() as f64 / n;
        for pair in x.chunks(2).zip(y.chunks(2)) {
            let ([x0, x1], [y0, y1]) = (pair.0, pair.1) else {
                panic!("points come in pairs")
            };
            assert_eq!(x0, x1, "a vertical step");
            assert!(y0 < y1);
            assert_eq!(*y1, exact(*x1), "the step's top is on the function");
            // Just below the step the function is at least the line's level
            // and at most a step and a sample above it.
            let before = exact(x0 - 1e-12);
            assert!(*y0 <= before + 1e-12 && before <= y0 + 1.0 / max_steps as f64 + 1.0 / n);
        }
        assert_eq!((y[0], y[y.len() - 1]), (0.0, 1.0));
        assert_eq!(x[x.len() - 1], w.iter().copied().fold(f64::MIN, f64::max));
    }

    #[test]
    fn a_sample_with_a_non_finite_w_is_refused() {
        assert!(matches!(
            set_statistics("x", &[1.0, f64::NAN, 2.0], None, 2.5, 100, 1),
            Err(AnalysisError::NonFinite { index: 1, .. })
        ));
    }
}
