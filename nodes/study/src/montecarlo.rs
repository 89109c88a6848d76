//! The Monte Carlo stage's config and its samples of running conditions.
//!
//! Taguchi's S/N ratio measures robustness at a handful of chosen
//! conditions on one track. This stage measures it directly: each
//! parameter set (the initial suspension and every candidate) runs at the
//! same `runs` sampled conditions (common random numbers), drawn from the
//! distributions of `[montecarlo]` by a seeded generator, each with its own
//! track realisation. The same config always draws the same samples, and a
//! sample's conditions and track seed are part of its job's inputs, so the
//! journal alone holds everything the statistics need.

use railopt_simulator::{Load, RunCondition};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::study::{StudyError, invalid};

/// A distribution of one running condition: a uniform range, or a weighted
/// list of values (a line's operating profile).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Distribution {
    /// Uniform on `[min, max]`.
    Range {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// `values[i]` with probability `weights[i] / Σ weights`.
    Weighted {
        /// The values.
        values: Vec<f64>,
        /// Their relative weights.
        weights: Vec<f64>,
    },
}

/// Relative weights of the three passenger loads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadWeights {
    /// Empty car.
    pub no: f64,
    /// Half the seats taken.
    pub half: f64,
    /// Every seat taken.
    pub full: f64,
}

/// Where each run's track comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackSamples {
    /// A new realisation of the spectrum per sample (the default): the
    /// section-to-section variation of the track is part of the measure.
    PerRun,
    /// The study's one track (`settings.track.seed`) for every sample.
    Fixed,
}

/// `[montecarlo]`: the stage's size, its distributions and its limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonteCarloConfig {
    /// Run the stage.
    pub enabled: bool,
    /// Samples per parameter set.
    pub runs: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// Speed (km/h).
    pub speed_kmh: Distribution,
    /// Passenger load.
    pub load: LoadWeights,
    /// Curve radius (m).
    pub radius_m: Distribution,
    /// Track of each sample.
    pub track: TrackSamples,
    /// The W above which a run counts as exceeding: `P(W > limit)`.
    pub limit_w: f64,
    /// Bootstrap resamples behind the mean's confidence interval.
    pub bootstrap_resamples: usize,
}

impl Default for MonteCarloConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            runs: 250,
            seed: 5,
            speed_kmh: Distribution::Range {
                min: 180.0,
                max: 300.0,
            },
            load: LoadWeights {
                no: 0.25,
                half: 0.5,
                full: 0.25,
            },
            radius_m: Distribution::Range {
                min: 6000.0,
                max: 9000.0,
            },
            track: TrackSamples::PerRun,
            limit_w: 2.5,
            bootstrap_resamples: 2000,
        }
    }
}

/// One sampled running condition and its track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloSample {
    /// Speed, load and radius.
    pub condition: RunCondition,
    /// Seed of the sample's track realisation.
    pub track_seed: u64,
}

/// A checked distribution: the cumulative weights of a list, or a range.
#[derive(Clone, Debug)]
enum Sampler {
    Range(f64, f64),
    Weighted(Vec<f64>, Weights),
}

/// Checked relative weights, as their running sums.
#[derive(Clone, Debug)]
struct Weights {
    cumulative: Vec<f64>,
}

impl Weights {
    fn check(field: &str, weights: &[f64]) -> Result<Self, StudyError> {
        if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(invalid(field, "weights must be finite and not negative"));
        }
        let cumulative: Vec<f64> = weights
            .iter()
            .scan(0.0, |sum, w| {
                *sum += w;
                Some(*sum)
            })
            .collect();
        if cumulative.last().is_none_or(|&total| total <= 0.0) {
            return Err(invalid(field, "weights must not all be zero"));
        }
        Ok(Self { cumulative })
    }

    /// An index drawn with probability proportional to its weight.
    fn draw(&self, rng: &mut ChaCha8Rng) -> usize {
        let total = self.cumulative.last().copied().unwrap_or(0.0);
        let u = rng.random::<f64>() * total;
        let k = self.cumulative.partition_point(|&c| c <= u);
        k.min(self.cumulative.len() - 1)
    }
}

impl Sampler {
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Sampler::Range(min, max) => {
                if min == max {
                    *min
                } else {
                    rng.random_range(*min..=*max)
                }
            }
            Sampler::Weighted(values, weights) => values[weights.draw(rng)],
        }
    }
}

fn weighted(field: &str, values: &[f64], weights: &[f64]) -> Result<Sampler, StudyError> {
    if values.is_empty() || values.len() != weights.len() {
        return Err(invalid(
            field,
            "needs as many weights as values, and at least one value",
        ));
    }
    Ok(Sampler::Weighted(
        values.to_vec(),
        Weights::check(field, weights)?,
    ))
}

fn positive_sampler(field: &str, distribution: &Distribution) -> Result<Sampler, StudyError> {
    let sampler = match distribution {
        Distribution::Range { min, max } => {
            if !(min.is_finite() && max.is_finite() && min <= max) {
                return Err(invalid(field, "needs finite min <= max"));
            }
            Sampler::Range(*min, *max)
        }
        Distribution::Weighted { values, weights } => weighted(field, values, weights)?,
    };
    let smallest = match &sampler {
        Sampler::Range(min, _) => *min,
        Sampler::Weighted(values, _) => values.iter().copied().fold(f64::INFINITY, f64::min),
    };
    if !(smallest.is_finite() && smallest > 0.0) {
        return Err(invalid(field, "values must be positive and finite"));
    }
    Ok(sampler)
}

impl MonteCarloConfig {
    /// Validates the section and draws its samples; `fixed_track_seed` is
    /// the study's track seed (used when `track = "fixed"`). An empty list
    /// when the stage is off.
    pub fn samples(&self, fixed_track_seed: u64) -> Result<Vec<MonteCarloSample>, StudyError> {
        if !self.enabled {
            return Ok(Vec::new());
        }
        if self.runs < 2 {
            return Err(invalid("montecarlo.runs", "needs at least 2 runs"));
        }
        if !(self.limit_w.is_finite() && self.limit_w > 0.0) {
            return Err(invalid("montecarlo.limit_w", "must be positive and finite"));
        }
        if self.bootstrap_resamples < 100 {
            return Err(invalid(
                "montecarlo.bootstrap_resamples",
                "needs at least 100 resamples",
            ));
        }
        let speed = positive_sampler("montecarlo.speed_kmh", &self.speed_kmh)?;
        let radius = positive_sampler("montecarlo.radius_m", &self.radius_m)?;
        let loads = [Load::No, Load::Half, Load::Full];
        let load = Weights::check(
            "montecarlo.load",
            &[self.load.no, self.load.half, self.load.full],
        )?;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        Ok((0..self.runs)
            .map(|_| {
                // Each sample takes its draws in one fixed order, so a
                // sample depends only on the seed and its index.
                let speed_kmh = speed.draw(&mut rng);
                let load = loads[load.draw(&mut rng)];
                let radius_m = radius.draw(&mut rng);
                let drawn_seed = rng.next_u64();
                MonteCarloSample {
                    condition: RunCondition {
                        speed_kmh,
                        load,
                        radius_m: Some(radius_m),
                    },
                    track_seed: match self.track {
                        TrackSamples::PerRun => drawn_seed,
                        TrackSamples::Fixed => fixed_track_seed,
                    },
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_draws_the_same_samples_and_another_seed_others() {
        let config = MonteCarloConfig::default();
        let a = config.samples(1).expect("valid");
        assert_eq!(a.len(), config.runs);
        assert_eq!(a, config.samples(1).expect("valid"));
        let other = MonteCarloConfig {
            seed: config.seed + 1,
            ..config.clone()
        };
        assert_ne!(a, other.samples(1).expect("valid"));
        let seeds: std::collections::BTreeSet<u64> = a.iter().map(|s| s.track_seed).collect();
        assert_eq!(seeds.len(), a.len(), "a new track per run");
        let fixed = MonteCarloConfig {
            track: TrackSamples::Fixed,
            ..config
        };
        assert!(
            fixed
                .samples(9)
                .expect("valid")
                .iter()
                .all(|s| s.track_seed == 9)
        );
    }

    #[test]
    fn samples_follow_their_distributions() {
        let config = MonteCarloConfig {
            runs: 20_000,
            speed_kmh: Distribution::Weighted {
                values: vec![250.0, 300.0, 350.0],
                weights: vec![1.0, 2.0, 1.0],
            },
            load: LoadWeights {
                no: 0.0,
                half: 3.0,
                full: 1.0,
            },
            ..MonteCarloConfig::default()
        };
        let samples = config.samples(1).expect("valid");
        let n = samples.len() as f64;
        let share = |keep: &dyn Fn(&MonteCarloSample) -> bool| {
            samples.iter().filter(|s| keep(s)).count() as f64 / n
        };
        // Binomial standard error at n = 20 000 is below 0.0035; 5 of them.
        let near = |got: f64, want: f64| (got - want).abs() < 0.0175;
        assert!(near(share(&|s| s.condition.speed_kmh == 300.0), 0.5));
        assert!(near(share(&|s| s.condition.speed_kmh == 250.0), 0.25));
        assert!(near(share(&|s| s.condition.load == Load::Full), 0.25));
        assert_eq!(share(&|s| s.condition.load == Load::No), 0.0);
        let radii: Vec<f64> = samples
            .iter()
            .filter_map(|s| s.condition.radius_m)
            .collect();
        assert!(radii.iter().all(|r| (6000.0..=9000.0).contains(r)));
        let mean = radii.iter().sum::<f64>() / n;
        // Uniform on [6000, 9000]: mean 7500, standard error 866/√n ≈ 6.1.
        assert!((mean - 7500.0).abs() < 31.0, "mean radius {mean}");
    }

    #[test]
    fn bad_distributions_are_refused_with_their_field() {
        let refused = |config: MonteCarloConfig, field: &str| {
            let error = config.samples(1).expect_err("refused").to_string();
            assert!(error.contains(field), "{error}");
        };
        let base = MonteCarloConfig::default();
        refused(
            MonteCarloConfig {
                speed_kmh: Distribution::Range {
                    min: 300.0,
                    max: 200.0,
                },
                ..base.clone()
            },
            "montecarlo.speed_kmh",
        );
        refused(
            MonteCarloConfig {
                radius_m: Distribution::Weighted {
                    values: vec![7000.0],
                    weights: vec![1.0, 2.0],
                },
                ..base.clone()
            },
            "montecarlo.radius_m",
        );
        refused(
            MonteCarloConfig {
                load: LoadWeights {
                    no: 0.0,
                    half: 0.0,
                    full: 0.0,
                },
                ..base.clone()
            },
            "montecarlo.load",
        );
        refused(
            MonteCarloConfig {
                runs: 1,
                ..base.clone()
            },
            "montecarlo.runs",
        );
        refused(
            MonteCarloConfig {
                speed_kmh: Distribution::Range {
                    min: -1.0,
                    max: 200.0,
                },
                ..base
            },
            "montecarlo.speed_kmh",
        );
    }

    #[test]
    fn a_section_in_toml_reads_both_kinds_of_distribution() {
        let config: MonteCarloConfig = toml::from_str(
            "runs = 10\nspeed_kmh = { values = [250.0, 300.0], weights = [1.0, 3.0] }\n\
             radius_m = { min = 7000.0, max = 7000.0 }\nload = { no = 1.0, half = 0.0, full = 0.0 }\n",
        )
        .expect("parses");
        let samples = config.samples(1).expect("valid");
        assert!(samples.iter().all(|s| s.condition.radius_m == Some(7000.0)
            && s.condition.load == Load::No
            && [250.0, 300.0].contains(&s.condition.speed_kmh)));
    }
}
