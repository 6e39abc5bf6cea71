//! Settings as data: what the problem-file schema ([`crate::problem_file`]) reads and the
//! computation steps use. A leaf: every type here has `Default`, serde and a `validate` that
//! names the key; none of them computes anything. The steps re-export them where they are
//! used ([`crate::vi::NewtonSettings`], [`crate::moo::ParetoSettings`], ...).

mod measure;
mod methods;
mod newton;
mod pareto;

pub use measure::Measure;
pub use methods::{MethodSettings, Nsga2Settings};
pub use newton::NewtonSettings;
pub use pareto::{HessianChoice, ParetoSettings};
