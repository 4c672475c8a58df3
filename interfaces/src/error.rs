//! [`ParamError`]: a value refused by its range or by a rule relating it to another key,
//! with the key, the value and what was allowed. Shared by the parameter set, the
//! range table and the scenario file, and below all three (so none imports another
//! for its error).

use core::fmt;

/// A parameter value that was refused, with the key, the value and the allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ParamError {
    /// The value is NaN or infinite.
    NotFinite {
        /// The scenario key, e.g. `formation.d0_m`.
        key: &'static str,
        /// The value that was given.
        value: f64,
    },
    /// The value lies outside its allowed closed range.
    OutOfRange {
        /// The scenario key, e.g. `formation.d0_m`.
        key: &'static str,
        /// The value that was given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// The value lies outside its allowed range `min < value ..= max` (the minimum excluded).
    NotAboveMin {
        /// The scenario key, e.g. `run.duration_s`.
        key: &'static str,
        /// The value that was given.
        value: f64,
        /// The value must be larger than this.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// The value breaks a rule that relates it to another key's value.
    Relation {
        /// The scenario key refused, e.g. `control.mu_max_am2`.
        key: &'static str,
        /// The value that was given.
        value: f64,
        /// The relation the value must hold to the other key: `<`, `<=`, `>`, `>=`.
        op: &'static str,
        /// The other key, e.g. `formation.mu_bar_am2`.
        other_key: &'static str,
        /// The other key's value.
        other_value: f64,
        /// Why the rule exists (one clause).
        why: &'static str,
    },
    /// A word-valued key (a mode, a filter) whose value is not allowed with the others.
    Choice {
        /// The scenario key refused, e.g. `sensor.mode`.
        key: &'static str,
        /// The value that was given, as written in the file, e.g. `relative`.
        value: &'static str,
        /// What is allowed instead (one clause).
        allowed: &'static str,
        /// Why (one clause).
        why: &'static str,
    },
    /// A key that the other keys make necessary is absent.
    Required {
        /// The absent key, e.g. `events.rho_m`.
        key: &'static str,
        /// What needs it (one clause), e.g. `with command = "set-target"`.
        why: &'static str,
    },
}

impl ParamError {
    /// The key that was refused.
    pub fn key(&self) -> &'static str {
        match *self {
            ParamError::NotFinite { key, .. }
            | ParamError::OutOfRange { key, .. }
            | ParamError::NotAboveMin { key, .. }
            | ParamError::Relation { key, .. }
            | ParamError::Choice { key, .. }
            | ParamError::Required { key, .. } => key,
        }
    }

    /// The value that was refused (NaN for a [`ParamError::Choice`], whose value is a word,
    /// and for a [`ParamError::Required`], which has none).
    pub fn value(&self) -> f64 {
        match *self {
            ParamError::NotFinite { value, .. }
            | ParamError::OutOfRange { value, .. }
            | ParamError::NotAboveMin { value, .. }
            | ParamError::Relation { value, .. } => value,
            // A word has no number: NaN compares unequal to every value.
            ParamError::Choice { .. } | ParamError::Required { .. } => f64::NAN,
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ParamError::NotFinite { key, value } => {
                write!(f, "{key} = {value} is not a finite number")
            }
            ParamError::OutOfRange {
                key,
                value,
                min,
                max,
            } => write!(
                f,
                "{key} = {value} is out of range: allowed {min:e} ..= {max:e}"
            ),
            ParamError::NotAboveMin {
                key,
                value,
                min,
                max,
            } => write!(
                f,
                "{key} = {value} is out of range: allowed {min:e} < value ..= {max:e}"
            ),
            ParamError::Relation {
                key,
                value,
                op,
                other_key,
                other_value,
                why,
            } => write!(
                f,
                "{key} = {value} is out of range: allowed {op} {other_key} = {other_value} ({why})"
            ),
            ParamError::Choice {
                key,
                value,
                allowed,
                why,
            } => write!(
                f,
                "{key} = \"{value}\" is refused: allowed {allowed} ({why})"
            ),
            ParamError::Required { key, why } => write!(f, "{key} is required {why}"),
        }
    }
}

impl core::error::Error for ParamError {}
