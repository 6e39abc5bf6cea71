//! Settings of the search for homotopy classes (the `[classes]` section of a problem file);
//! the search itself is `app/classes.rs`.

use serde::{Deserialize, Serialize};

use super::SettingError;

/// How `dmoc classes`, `dmoc ocp --global` and `dmoc pareto --global` look for the classes of
/// the deterministic problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClassSettings {
    /// Seeded random initial guesses beside the structured ones.
    pub starts: usize,
    /// Seed of the random guesses (and of the inverse-kinematics starts); a search is
    /// deterministic for a seed.
    pub seed: u64,
    /// Window of the windings: every angle's final configuration is shifted by
    /// `−turns … turns` whole turns (`2π` each), within the joint limits where there are limits.
    pub turns: usize,
    /// Most structured guesses (inverse-kinematics roots × windings, in order of fewer turns).
    pub max_structured: usize,
    /// Most inverse-kinematics roots (configurations that zero the task at rest) tried.
    pub ik_roots: usize,
    /// Two optimal motions are one class when no node coordinate differs by more than
    /// `tolerance · max(1, range)` (rad or m), `range` the larger motion's largest coordinate
    /// range.
    pub tolerance: f64,
    /// Structured guesses of the check after a plain `dmoc ocp` / `dmoc pareto` (one turn of
    /// one angle each way, the other inverse-kinematics roots); 0 switches the check off.
    pub check_starts: usize,
}

impl Default for ClassSettings {
    fn default() -> Self {
        ClassSettings {
            starts: 8,
            seed: 1,
            turns: 1,
            max_structured: 48,
            ik_roots: 4,
            tolerance: 1e-3,
            check_starts: 6,
        }
    }
}

impl ClassSettings {
    /// Check every setting (errors name the key, as in a problem file).
    pub fn validate(&self) -> Result<(), SettingError> {
        let bad =
            |name: &str, reason: String| Err(SettingError::new(format!("classes.{name}"), reason));
        if self.starts == 0 {
            return bad(
                "starts",
                "must be at least 1 (seeded random guesses beside the structured ones)".into(),
            );
        }
        if self.turns > 8 {
            return bad("turns", format!("must be at most 8 (got {})", self.turns));
        }
        if self.ik_roots == 0 {
            return bad("ik_roots", "must be at least 1 (got 0)".into());
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return bad(
                "tolerance",
                format!("must be in (0, 1) (got {})", self.tolerance),
            );
        }
        Ok(())
    }
}
