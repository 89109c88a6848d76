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

use std::collections::BTreeMap;

use railopt_simulator::Load;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::factors::{FactorSpace, Levels, StudyFactor};
use crate::study::{FactorLevels, StudyError, invalid, names_of};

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

/// The distribution of one noise factor in the general form: load weights
/// for the load, a range or a weighted list for any other.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum NoiseDistribution {
    /// Relative weights of the three loads.
    Loads(LoadWeights),
    /// A range or a weighted list of numbers.
    Numbers(Distribution),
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
///
/// The distributions come in two forms: the paper's fields (`speed_kmh`,
/// `load`, `radius_m`), for a study whose noise factors are the paper's,
/// and `noise`, a distribution per noise factor. A noise factor `noise`
/// leaves out, in a study of other noise factors, is uniform over its
/// robust levels' range (a load: its robust levels, equally likely).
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
    /// The general form: a distribution per noise factor.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub noise: BTreeMap<String, NoiseDistribution>,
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
            noise: BTreeMap::new(),
            track: TrackSamples::PerRun,
            limit_w: 2.5,
            bootstrap_resamples: 2000,
        }
    }
}

/// One sampled running condition and its track.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloSample {
    /// Every noise factor's value, in study order (a load as its share).
    pub noise: Vec<f64>,
    /// Seed of the sample's track realisation.
    pub track_seed: u64,
}

/// A checked distribution: the cumulative weights of a list, or a range.
#[derive(Clone, Debug)]
enum Sampler {
    Range(f64, f64),
    Weighted(Vec<f64>, Weights),
}

const LOADS: [Load; 3] = [Load::No, Load::Half, Load::Full];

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

fn any_sampler(field: &str, distribution: &Distribution) -> Result<Sampler, StudyError> {
    match distribution {
        Distribution::Range { min, max } => {
            if !(min.is_finite() && max.is_finite() && min <= max) {
                return Err(invalid(field, "needs finite min <= max"));
            }
            Ok(Sampler::Range(*min, *max))
        }
        Distribution::Weighted { values, weights } => {
            if values.iter().any(|v| !v.is_finite()) {
                return Err(invalid(field, "values must be finite"));
            }
            weighted(field, values, weights)
        }
    }
}

fn load_sampler(field: &str, weights: &LoadWeights) -> Result<Sampler, StudyError> {
    let shares = LOADS.map(Load::fraction).to_vec();
    Ok(Sampler::Weighted(
        shares,
        Weights::check(field, &[weights.no, weights.half, weights.full])?,
    ))
}

/// The sampler of a noise factor the general form leaves out: uniform
/// over its robust levels' range, a load's robust levels equally likely.
fn derived_sampler(factor: &StudyFactor, robust: &FactorLevels) -> Result<Sampler, StudyError> {
    let field = format!("robust.levels.{}", factor.name);
    match robust.get(&factor.name) {
        Some(Levels::Loads(loads)) => {
            let weight = |load: Load| f64::from(u8::from(loads.contains(&load)));
            load_sampler(
                &field,
                &LoadWeights {
                    no: weight(Load::No),
                    half: weight(Load::Half),
                    full: weight(Load::Full),
                },
            )
        }
        Some(levels) => {
            let (min, max) = levels.bounds();
            any_sampler(&field, &Distribution::Range { min, max })
        }
        None => Err(invalid(&field, "a factor of the study needs levels")),
    }
}

impl MonteCarloConfig {
    /// Whether the paper's distribution fields are as they come by default.
    fn paper_fields_untouched(&self) -> bool {
        let default = Self::default();
        self.speed_kmh == default.speed_kmh
            && self.load == default.load
            && self.radius_m == default.radius_m
    }

    /// One sampler per noise factor, in study order.
    fn samplers(
        &self,
        space: &FactorSpace,
        robust: &FactorLevels,
        paper_noise: bool,
    ) -> Result<Vec<Sampler>, StudyError> {
        let noise = space.noise();
        if self.noise.is_empty() && paper_noise {
            return noise
                .iter()
                .map(|factor| match factor.name.as_str() {
                    "speed_kmh" => positive_sampler("montecarlo.speed_kmh", &self.speed_kmh),
                    "radius_m" => positive_sampler("montecarlo.radius_m", &self.radius_m),
                    _ => load_sampler("montecarlo.load", &self.load),
                })
                .collect();
        }
        if !self.paper_fields_untouched() {
            return Err(invalid(
                "montecarlo",
                if self.noise.is_empty() {
                    "the fields speed_kmh, load and radius_m are the paper's noise factors; this study's take montecarlo.noise"
                } else {
                    "write either the paper's fields (speed_kmh, load, radius_m) or noise, not both"
                },
            ));
        }
        if let Some(name) = self
            .noise
            .keys()
            .find(|name| !noise.iter().any(|f| &f.name == *name))
        {
            return Err(invalid(
                &format!("montecarlo.noise.{name}"),
                format!("not a noise factor; they are {}", names_of(noise)),
            ));
        }
        noise
            .iter()
            .map(|factor| {
                let field = format!("montecarlo.noise.{}", factor.name);
                match (self.noise.get(&factor.name), factor.is_load()) {
                    (None, _) => derived_sampler(factor, robust),
                    (Some(NoiseDistribution::Loads(weights)), true) => {
                        load_sampler(&field, weights)
                    }
                    (Some(NoiseDistribution::Numbers(d)), false) => any_sampler(&field, d),
                    (Some(_), true) => Err(invalid(
                        &field,
                        "a load's distribution is { no = …, half = …, full = … }",
                    )),
                    (Some(_), false) => Err(invalid(
                        &field,
                        "needs { min = …, max = … } or { values = […], weights = […] }",
                    )),
                }
            })
            .collect()
    }

    /// Validates the section and draws its samples; `fixed_track_seed` is
    /// the study's track seed (used when `track = "fixed"`). An empty list
    /// when the stage is off.
    pub fn samples(
        &self,
        fixed_track_seed: u64,
        space: &FactorSpace,
        robust: &FactorLevels,
    ) -> Result<Vec<MonteCarloSample>, StudyError> {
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
        let paper_noise = self.noise.is_empty() && space.has_paper_noise();
        let samplers = self.samplers(space, robust, paper_noise)?;
        // The paper's form draws speed, load and radius in that order
        // whatever the order of the noise factors, as it always has.
        let draw_order: Vec<usize> = if paper_noise {
            ["speed_kmh", "load", "radius_m"]
                .iter()
                .filter_map(|name| space.noise().iter().position(|f| f.name == *name))
                .collect()
        } else {
            (0..samplers.len()).collect()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        Ok((0..self.runs)
            .map(|_| {
                // Each sample takes its draws in one fixed order, so a
                // sample depends only on the seed and its index.
                let mut noise = vec![0.0; samplers.len()];
                for &k in &draw_order {
                    noise[k] = samplers[k].draw(&mut rng);
                }
                let drawn_seed = rng.next_u64();
                MonteCarloSample {
                    noise,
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
    use crate::factors::FactorsConfig;
    use crate::study::RobustConfig;

    fn paper() -> FactorSpace {
        FactorSpace::check(&FactorsConfig::default(), |_| Ok(())).expect("valid")
    }

    fn draw(config: &MonteCarloConfig, seed: u64) -> Result<Vec<MonteCarloSample>, StudyError> {
        config.samples(seed, &paper(), &RobustConfig::default().levels)
    }

    #[test]
    fn the_same_seed_draws_the_same_samples_and_another_seed_others() {
        let config = MonteCarloConfig::default();
        let a = draw(&config, 1).expect("valid");
        assert_eq!(a.len(), config.runs);
        assert_eq!(a, draw(&config, 1).expect("valid"));
        let other = MonteCarloConfig {
            seed: config.seed + 1,
            ..config.clone()
        };
        assert_ne!(a, draw(&other, 1).expect("valid"));
        let seeds: std::collections::BTreeSet<u64> = a.iter().map(|s| s.track_seed).collect();
        assert_eq!(seeds.len(), a.len(), "a new track per run");
        let fixed = MonteCarloConfig {
            track: TrackSamples::Fixed,
            ..config
        };
        assert!(
            draw(&fixed, 9)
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
        let samples = draw(&config, 1).expect("valid");
        let n = samples.len() as f64;
        let share = |keep: &dyn Fn(&MonteCarloSample) -> bool| {
            samples.iter().filter(|s| keep(s)).count() as f64 / n
        };
        // Binomial standard error at n = 20 000 is below 0.0035; 5 of them.
        let near = |got: f64, want: f64| (got - want).abs() < 0.0175;
        assert!(near(share(&|s| s.noise[0] == 300.0), 0.5));
        assert!(near(share(&|s| s.noise[0] == 250.0), 0.25));
        assert!(near(share(&|s| s.noise[1] == 1.0), 0.25));
        assert_eq!(share(&|s| s.noise[1] == 0.0), 0.0);
        let radii: Vec<f64> = samples.iter().map(|s| s.noise[2]).collect();
        assert!(radii.iter().all(|r| (6000.0..=9000.0).contains(r)));
        let mean = radii.iter().sum::<f64>() / n;
        // Uniform on [6000, 9000]: mean 7500, standard error 866/√n ≈ 6.1.
        assert!((mean - 7500.0).abs() < 31.0, "mean radius {mean}");
    }

    #[test]
    fn bad_distributions_are_refused_with_their_field() {
        let refused = |config: MonteCarloConfig, field: &str| {
            let error = draw(&config, 1).expect_err("refused").to_string();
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
        let samples = draw(&config, 1).expect("valid");
        assert!(samples.iter().all(|s| s.noise[2] == 7000.0
            && s.noise[1] == 0.0
            && [250.0, 300.0].contains(&s.noise[0])));
    }
}
