//! A study's factors: which inputs it varies, in which role, and their
//! values by name.
//!
//! `[factors]` names the control factors (what the design chooses) and
//! the noise factors (what the train meets in service). Every point of a
//! study is a vector of all factors' values, control factors first, each
//! list in the order written; a passenger load is its share of the
//! capacity. The defaults are the paper's four suspension parameters and
//! its three running conditions.
//!
//! A name's unit comes from its suffix where it has one (`_kn_per_m`,
//! `_kmh`, `_t`, …); the name without it is the factor's short name, the
//! one tables and figures show.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Mutex, OnceLock};

use railopt_simulator::Load;
use railopt_simulator::parameters::LOAD;
use serde::{Deserialize, Serialize};

use crate::study::{StudyError, invalid};

/// The paper's control factors: Kpz, Cpz, Ksz, Csz.
pub const PAPER_CONTROL: [&str; 4] = [
    "kpz_kn_per_m",
    "cpz_kns_per_m",
    "ksz_kn_per_m",
    "csz_kns_per_m",
];

/// The paper's noise factors, in the order of its training design.
pub const PAPER_NOISE: [&str; 3] = ["speed_kmh", LOAD, "radius_m"];

/// The paper's outer array (Table 4) puts the load in its first column.
pub const PAPER_OUTER_COLUMNS: [&str; 3] = [LOAD, "speed_kmh", "radius_m"];

/// Most control factors a study may have (the decision's wire form holds
/// this many values a candidate).
pub const MAX_CONTROL_FACTORS: usize = 16;

/// Most noise factors a study may have.
pub const MAX_NOISE_FACTORS: usize = 16;

/// Unit suffixes of factor names and the unit each stands for, longest
/// first so `_kns_per_m` wins over `_m`.
const UNIT_SUFFIXES: &[(&str, &str)] = &[
    ("_knm_per_rad", "kN·m/rad"),
    ("_kns_per_m", "kN·s/m"),
    ("_kn_per_m", "kN/m"),
    ("_n_per_m", "N/m"),
    ("_percent", "%"),
    ("_t_m2", "t·m²"),
    ("_kmh", "km/h"),
    ("_deg", "°"),
    ("_rad", "rad"),
    ("_hz", "Hz"),
    ("_mm", "mm"),
    ("_kg", "kg"),
    ("_kn", "kN"),
    ("_t", "t"),
    ("_m", "m"),
    ("_s", "s"),
];

/// The unit a factor name's suffix stands for, and the name without it.
/// The load's unit is its share of the capacity; a name without a known
/// suffix has no unit.
pub fn unit_and_short_name(name: &str) -> (&'static str, &str) {
    if name == LOAD {
        return ("share of capacity", LOAD);
    }
    UNIT_SUFFIXES
        .iter()
        .find_map(|(suffix, unit)| {
            name.strip_suffix(suffix)
                .filter(|short| !short.is_empty())
                .map(|short| (*unit, short))
        })
        .unwrap_or(("", name))
}

/// `[factors]`: the names of the control and the noise factors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FactorsConfig {
    /// What the design chooses: the inner array's columns.
    pub control: Vec<String>,
    /// What service varies: the outer array's columns.
    pub noise: Vec<String>,
}

impl Default for FactorsConfig {
    fn default() -> Self {
        Self {
            control: PAPER_CONTROL.map(str::to_owned).to_vec(),
            noise: PAPER_NOISE.map(str::to_owned).to_vec(),
        }
    }
}

/// Whether a factor is chosen by the design or met in service.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A control factor.
    Control,
    /// A noise factor.
    Noise,
}

/// One checked factor of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyFactor {
    /// The name, as the config writes it.
    pub name: String,
    /// What the name without its unit suffix reads as.
    pub short: FactorName,
    /// The unit from the name's suffix (empty without one).
    pub unit: &'static str,
    /// Its role.
    pub role: Role,
}

impl StudyFactor {
    /// Whether this is the passenger load (levels `no`, `half`, `full`).
    pub fn is_load(&self) -> bool {
        self.name == LOAD
    }
}

/// A study's factors, checked: control factors first, then noise factors.
#[derive(Clone, Debug, PartialEq)]
pub struct FactorSpace {
    factors: Vec<StudyFactor>,
    controls: usize,
}

impl FactorSpace {
    /// Checks `[factors]`: both lists non-empty and within their maximum,
    /// no name twice, none in both roles, short names distinct, and
    /// (`accepts`) every name one the model takes.
    pub fn check(
        config: &FactorsConfig,
        accepts: impl Fn(&str) -> Result<(), String>,
    ) -> Result<Self, StudyError> {
        for (field, list, max) in [
            ("factors.control", &config.control, MAX_CONTROL_FACTORS),
            ("factors.noise", &config.noise, MAX_NOISE_FACTORS),
        ] {
            if list.is_empty() {
                return Err(invalid(field, "needs at least one factor"));
            }
            if list.len() > max {
                return Err(invalid(
                    field,
                    format!("{} factors; a study holds at most {max}", list.len()),
                ));
            }
        }
        let mut factors = Vec::new();
        let mut seen: BTreeMap<&str, &str> = BTreeMap::new();
        let mut shorts: BTreeMap<&str, &str> = BTreeMap::new();
        for (field, list, role) in [
            ("factors.control", &config.control, Role::Control),
            ("factors.noise", &config.noise, Role::Noise),
        ] {
            for name in list {
                if let Some(earlier) = seen.insert(name, field) {
                    let reason = if earlier == field {
                        format!("`{name}` is listed twice")
                    } else {
                        format!("`{name}` is in {earlier} too: a factor has one role")
                    };
                    return Err(invalid(field, reason));
                }
                if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    return Err(invalid(
                        field,
                        format!("`{name}`: a factor's name is letters, digits and `_`"),
                    ));
                }
                accepts(name).map_err(|reason| invalid(field, reason))?;
                let (unit, short) = unit_and_short_name(name);
                if let Some(other) = shorts.insert(short, name) {
                    return Err(invalid(
                        field,
                        format!(
                            "`{name}` and `{other}` both read as `{short}` without their units; name them apart"
                        ),
                    ));
                }
                factors.push(StudyFactor {
                    name: name.clone(),
                    short: FactorName::intern(short),
                    unit,
                    role,
                });
            }
        }
        Ok(Self {
            factors,
            controls: config.control.len(),
        })
    }

    /// Every factor, control factors first.
    pub fn all(&self) -> &[StudyFactor] {
        &self.factors
    }

    /// Whether the noise factors are the paper's three, in any order.
    pub fn has_paper_noise(&self) -> bool {
        let mine: BTreeSet<&str> = self.noise().iter().map(|f| f.name.as_str()).collect();
        mine == PAPER_NOISE.into_iter().collect()
    }

    /// The control factors.
    pub fn control(&self) -> &[StudyFactor] {
        &self.factors[..self.controls]
    }

    /// The noise factors.
    pub fn noise(&self) -> &[StudyFactor] {
        &self.factors[self.controls..]
    }

    /// Number of factors (the surrogate's dimension).
    pub fn len(&self) -> usize {
        self.factors.len()
    }

    /// Whether there are none (never, once checked).
    pub fn is_empty(&self) -> bool {
        self.factors.is_empty()
    }

    /// The position of factor `name` among all factors.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.factors.iter().position(|f| f.name == name)
    }

    /// The short names, in order (the surrogate's input names).
    pub fn short_names(&self) -> Vec<String> {
        self.factors.iter().map(|f| f.short.to_string()).collect()
    }

    /// `values` (one per factor of `factors`) by name, the load by its level name.
    pub fn named(factors: &[StudyFactor], values: &[f64]) -> FactorValues {
        FactorValues(
            factors
                .iter()
                .zip(values)
                .map(|(factor, &value)| {
                    let value = if factor.is_load() {
                        FactorValue::Load(Load::nearest(value))
                    } else {
                        FactorValue::Number(value)
                    };
                    (factor.name.clone(), value)
                })
                .collect(),
        )
    }
}

/// A factor's short name, interned: stages name the factor a sweep varies
/// and stay `Copy`, and a study has a few dozen names at most, so each
/// distinct name is kept once for the life of the process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FactorName(&'static str);

impl FactorName {
    /// The interned name.
    pub fn intern(name: &str) -> Self {
        static NAMES: OnceLock<Mutex<BTreeSet<&'static str>>> = OnceLock::new();
        let names = NAMES.get_or_init(Mutex::default);
        // A poisoned lock only means another thread panicked while
        // inserting; the set itself is still a valid set of names.
        let mut names = names
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(&known) = names.get(name) {
            return Self(known);
        }
        let leaked: &'static str = Box::leak(name.to_owned().into_boxed_str());
        names.insert(leaked);
        Self(leaked)
    }

    /// The name.
    pub fn as_str(self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for FactorName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl Serialize for FactorName {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for FactorName {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        Ok(Self::intern(&name))
    }
}

/// One factor's value as a file writes it: a number, or a load level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FactorValue {
    /// A number.
    Number(f64),
    /// A passenger load.
    Load(Load),
}

impl FactorValue {
    /// The value as a point coordinate (a load as its share).
    pub fn number(self) -> f64 {
        match self {
            Self::Number(value) => value,
            Self::Load(load) => load.fraction(),
        }
    }
}

/// Factors' values by name, in the study's factor order: the form a
/// journal line and `results.json` write them in.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FactorValues(pub Vec<(String, FactorValue)>);

impl FactorValues {
    /// The values as point coordinates, in order.
    pub fn numbers(&self) -> Vec<f64> {
        self.0.iter().map(|(_, value)| value.number()).collect()
    }

    /// Whether it holds no value.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value of factor `name`.
    pub fn get(&self, name: &str) -> Option<FactorValue> {
        self.0
            .iter()
            .find(|(key, _)| key == name)
            .map(|(_, value)| *value)
    }
}

impl Serialize for FactorValues {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for FactorValues {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct InOrder;
        impl<'de> serde::de::Visitor<'de> for InOrder {
            type Value = FactorValues;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a table of factor values by name")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Self::Value, A::Error> {
                let mut values = Vec::new();
                while let Some(entry) = map.next_entry::<String, FactorValue>()? {
                    values.push(entry);
                }
                Ok(FactorValues(values))
            }
        }
        deserializer.deserialize_map(InOrder)
    }
}

/// Checks a list of numbers: finite, distinct, and positive when asked.
pub(crate) fn check_levels(field: &str, levels: &[f64], positive: bool) -> Result<(), StudyError> {
    if levels.is_empty() {
        return Err(invalid(field, "needs at least one level"));
    }
    for &value in levels {
        if !value.is_finite() {
            return Err(invalid(field, format!("level {value} is not finite")));
        }
        if positive && value <= 0.0 {
            return Err(invalid(field, format!("level {value} must be positive")));
        }
    }
    let distinct: BTreeSet<u64> = levels.iter().map(|value| value.to_bits()).collect();
    if distinct.len() != levels.len() {
        return Err(invalid(field, "levels must be distinct"));
    }
    Ok(())
}

/// One factor's levels: numbers, or passenger loads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Levels {
    /// Numeric levels.
    Numbers(Vec<f64>),
    /// Load levels (`"no"`, `"half"`, `"full"`).
    Loads(Vec<Load>),
}

impl Levels {
    /// The levels as point coordinates (loads as their shares).
    pub fn numbers(&self) -> Vec<f64> {
        match self {
            Self::Numbers(values) => values.clone(),
            Self::Loads(loads) => loads.iter().map(|load| load.fraction()).collect(),
        }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        match self {
            Self::Numbers(values) => values.len(),
            Self::Loads(loads) => loads.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(lowest, highest)` level, as coordinates.
    pub fn bounds(&self) -> (f64, f64) {
        self.numbers()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &value| {
                (lo.min(value), hi.max(value))
            })
    }

    /// Checks the list for factor `factor`; `field` is its config path.
    pub fn check(&self, field: &str, factor: &StudyFactor) -> Result<(), StudyError> {
        match (self, factor.is_load()) {
            (Self::Numbers(values), false) => check_levels(field, values, false)?,
            (Self::Loads(loads), true) => {
                if loads.is_empty() {
                    return Err(invalid(field, "needs at least one level"));
                }
                let distinct: BTreeSet<&str> = loads.iter().map(|load| load.name()).collect();
                if distinct.len() != loads.len() {
                    return Err(invalid(field, "levels must be distinct"));
                }
            }
            // An empty list parses as numbers; say what is missing.
            (Self::Numbers(values), true) if values.is_empty() => {
                return Err(invalid(field, "needs at least one level"));
            }
            (Self::Numbers(_), true) => {
                return Err(invalid(
                    field,
                    "load levels are \"no\", \"half\" or \"full\"",
                ));
            }
            (Self::Loads(_), false) => {
                return Err(invalid(field, "levels of this factor are numbers"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accept_all(_: &str) -> Result<(), String> {
        Ok(())
    }

    fn space(control: &[&str], noise: &[&str]) -> Result<FactorSpace, StudyError> {
        FactorSpace::check(
            &FactorsConfig {
                control: control.iter().map(|s| (*s).to_owned()).collect(),
                noise: noise.iter().map(|s| (*s).to_owned()).collect(),
            },
            accept_all,
        )
    }

    #[test]
    fn units_and_short_names_come_from_the_suffix() {
        let cases = [
            ("kpz_kn_per_m", "kN/m", "kpz"),
            ("cpz_kns_per_m", "kN·s/m", "cpz"),
            ("speed_kmh", "km/h", "speed"),
            ("radius_m", "m", "radius"),
            ("car_body_mass_t", "t", "car_body_mass"),
            (
                "car_body_pitch_inertia_t_m2",
                "t·m²",
                "car_body_pitch_inertia",
            ),
            ("anti_roll_bar_knm_per_rad", "kN·m/rad", "anti_roll_bar"),
            ("track_quality", "", "track_quality"),
            ("conicity", "", "conicity"),
            ("_m", "", "_m"),
            (LOAD, "share of capacity", LOAD),
        ];
        for (name, unit, short) in cases {
            assert_eq!(unit_and_short_name(name), (unit, short), "{name}");
        }
    }

    #[test]
    fn the_paper_factors_are_the_default() {
        let space = FactorSpace::check(&FactorsConfig::default(), accept_all).expect("valid");
        assert_eq!(
            space.short_names(),
            ["kpz", "cpz", "ksz", "csz", "speed", "load", "radius"]
        );
        assert_eq!(space.control().len(), 4);
        assert!(space.noise().iter().all(|f| f.role == Role::Noise));
    }

    #[test]
    fn bad_factor_lists_are_refused_naming_the_field() {
        let refused = |result: Result<FactorSpace, StudyError>, field: &str, words: &str| {
            let error = result.expect_err("refused").to_string();
            assert!(error.contains(field) && error.contains(words), "{error}");
        };
        refused(
            space(&[], &["speed_kmh"]),
            "factors.control",
            "at least one",
        );
        refused(space(&["a"], &[]), "factors.noise", "at least one");
        refused(space(&["a", "b", "a"], &["c"]), "factors.control", "twice");
        refused(space(&["a", "b"], &["c", "a"]), "factors.noise", "one role");
        refused(
            space(&["mass_t", "mass_kg"], &["c"]),
            "factors.control",
            "`mass`",
        );
        refused(space(&["a b"], &["c"]), "factors.control", "letters");
        let many: Vec<String> = (0..=MAX_CONTROL_FACTORS).map(|k| format!("x{k}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        refused(space(&many, &["c"]), "factors.control", "at most 16");
        let unknown = FactorSpace::check(&FactorsConfig::default(), |name| {
            if name == "radius_m" {
                Err(format!("no `{name}` here"))
            } else {
                Ok(())
            }
        });
        refused(unknown, "factors.noise", "no `radius_m` here");
    }

    #[test]
    fn factor_values_keep_their_order_through_json() {
        let space = FactorSpace::check(&FactorsConfig::default(), accept_all).expect("valid");
        let values = FactorSpace::named(
            space.all(),
            &[1000.0, 25.0, 154.0, 40.0, 260.0, 1.0, 8000.0],
        );
        let text = serde_json::to_string(&values).expect("serialises");
        assert_eq!(
            text,
            r#"{"kpz_kn_per_m":1000.0,"cpz_kns_per_m":25.0,"ksz_kn_per_m":154.0,"csz_kns_per_m":40.0,"speed_kmh":260.0,"load":"full","radius_m":8000.0}"#
        );
        let back: FactorValues = serde_json::from_str(&text).expect("parses");
        assert_eq!(back, values);
        assert_eq!(
            back.numbers(),
            [1000.0, 25.0, 154.0, 40.0, 260.0, 1.0, 8000.0]
        );
    }

    #[test]
    fn interned_names_are_one_string() {
        let a = FactorName::intern("bending_frequency");
        let b = FactorName::intern(&String::from("bending_frequency"));
        assert!(std::ptr::eq(a.as_str(), b.as_str()));
        let json = serde_json::to_string(&a).expect("serialises");
        assert_eq!(
            serde_json::from_str::<FactorName>(&json).expect("parses"),
            a
        );
    }
}
