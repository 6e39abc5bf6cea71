//! Settings as data: what the problem-file schema ([`crate::problem_file`]) reads and the
//! computation steps use. A leaf: every type here has `Default`, serde and a `validate` that
//! names the key; none of them computes anything. The steps re-export them where they are
//! used ([`crate::vi::NewtonSettings`], [`crate::moo::ParetoSettings`], ...).

mod classes;
mod measure;
mod methods;
mod newton;
mod pareto;

pub use classes::ClassSettings;
pub use measure::Measure;

/// A setting that is out of its range: the key (as in a problem file, e.g. `pareto.points`)
/// and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid option `{key}`: {reason}")]
pub struct SettingError {
    /// The setting's key.
    pub key: String,
    /// What is wrong with its value.
    pub reason: String,
}

impl SettingError {
    /// `key` is wrong because of `reason`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        SettingError {
            key: key.into(),
            reason: reason.into(),
        }
    }
}
pub use methods::{MethodSettings, Nsga2Settings};
pub use newton::NewtonSettings;
pub use pareto::{HessianChoice, LimitMode, ParetoSettings};
