//! How much memory a sweep over the samples holds, checked before a front starts.
//!
//! A sweep at the Gauss–Newton level over `n` samples of `n_u` controls and a terminal
//! residual of dimension `d` keeps, in `n_g = ⌈n/32⌉` groups:
//!
//! ```text
//!   stacked rows  A = [√(2|wⱼ|) ∂rᵢ/∂u]   n · d · n_u            (twice with negative weights)
//!   group blocks  Gᵍ = A_g A_gᵀ          n_g · n_u²
//!   tree leaves   [Σ wⱼYⱼ, ∇, G]         n_g · (1 + n_u + n_u²)
//! ```
//!
//! numbers of 8 bytes each; a measure other than the mean adds the per-sample gradients
//! `n · n_u` and drops the Gauss–Newton terms. A paper-sized front (1156 samples, 38 controls,
//! 4 residuals) needs 2.3 MB; a 200³ grid with 80 controls and 6 residuals 56 GB. [`check`]
//! compares that figure with the memory the kernel reports available (`MemAvailable` of
//! `/proc/meminfo`, or `DMOC_MEMORY_LIMIT_GB` when set), so that a run too large for the
//! machine ends at once with an error and its remedies instead of an abort in the middle of an
//! allocation. The check is an estimate of the sweep's buffers, not of the whole process.

use crate::error::Error;

use super::groups::GROUP;

/// The sizes of one rank's share of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SweepShape {
    /// Samples this process simulates (its share under MPI).
    pub samples: usize,
    /// Controls `n_u = K m`.
    pub controls: usize,
    /// Terminal residual dimension `d`.
    pub residuals: usize,
    /// The Gauss–Newton level is used (`hessian = "gauss-newton"`, the mean measure).
    pub gauss_newton: bool,
    /// A measure other than the mean (per-sample values and gradients are kept).
    pub per_sample: bool,
    /// Some sample weight is negative (a Smolyak rule): the signed rows are kept too.
    pub signed: bool,
}

impl SweepShape {
    /// Bytes the sweep keeps (the formulas of the module docs), saturating.
    pub fn bytes(&self) -> u64 {
        let n = self.samples as u64;
        let nu = self.controls as u64;
        let d = self.residuals.max(1) as u64;
        let groups = n.div_ceil(GROUP as u64);
        let gn = self.gauss_newton && !self.per_sample;
        let mut words = groups.saturating_mul(1 + nu);
        if gn {
            let copies = if self.signed { 2 } else { 1 };
            let rows = n
                .saturating_mul(d)
                .saturating_mul(nu)
                .saturating_mul(copies);
            let blocks = groups.saturating_mul(nu).saturating_mul(nu);
            words = words
                .saturating_add(rows)
                .saturating_add(blocks.saturating_mul(2));
        }
        if self.per_sample {
            words = words.saturating_add(n.saturating_mul(nu + 1));
        }
        words.saturating_mul(8)
    }
}

/// The memory this process may use (bytes): `DMOC_MEMORY_LIMIT_GB` (decimal gigabytes) when
/// set, else the kernel's `MemAvailable`; `None` when neither is known (no check then).
pub(crate) fn available() -> Option<u64> {
    if let Ok(v) = std::env::var("DMOC_MEMORY_LIMIT_GB") {
        if let Ok(gb) = v.trim().parse::<f64>() {
            if gb.is_finite() && gb > 0.0 {
                return Some((gb * 1e9) as u64);
            }
        }
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    meminfo_available(&text)
}

/// `MemAvailable` of a `/proc/meminfo` text, in bytes.
fn meminfo_available(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// An error when the sweep of `shape` needs more than `available` bytes.
pub(crate) fn check_against(shape: &SweepShape, available: Option<u64>) -> Result<(), Error> {
    let need = shape.bytes();
    let Some(avail) = available else {
        return Ok(());
    };
    if need <= avail {
        return Ok(());
    }
    let what = if shape.gauss_newton && !shape.per_sample {
        "the Gauss-Newton sweep"
    } else {
        "the sample sweep"
    };
    let mut advice = vec!["fewer samples (a sparse rule: smolyak, sobol, or fewer nodes)"];
    if shape.gauss_newton && !shape.per_sample {
        advice.push("hessian = \"quasi-newton\" in [pareto] (keeps no rows)");
    }
    advice.push("more MPI ranks on more machines (each keeps its share)");
    advice.push("DMOC_MEMORY_LIMIT_GB to set the limit by hand");
    Err(Error::Memory(format!(
        "{what} of {} samples with {} controls needs {}, {} available: use {}",
        shape.samples,
        shape.controls,
        size(need),
        size(avail),
        advice.join(", or ")
    )))
}

/// `b` bytes as decimal megabytes or gigabytes.
fn size(b: u64) -> String {
    if b >= 1_000_000_000 {
        format!("{:.1} GB", b as f64 / 1e9)
    } else {
        format!("{:.1} MB", b as f64 / 1e6)
    }
}

/// [`check_against`] the memory [`available`] to this process.
pub(crate) fn check(shape: &SweepShape) -> Result<(), Error> {
    check_against(shape, available())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(samples: usize, gauss_newton: bool) -> SweepShape {
        SweepShape {
            samples,
            controls: 80,
            residuals: 6,
            gauss_newton,
            per_sample: false,
            signed: false,
        }
    }

    #[test]
    fn figures_of_the_module_docs() {
        // the paper's front: 34² samples, 2 × 19 controls, 4 residuals
        let paper = SweepShape {
            samples: 1156,
            controls: 38,
            residuals: 4,
            ..shape(0, true)
        };
        let mb = paper.bytes() as f64 / 1e6;
        assert!((2.0..2.5).contains(&mb), "{mb} MB");
        let big = shape(200 * 200 * 200, true).bytes() as f64 / 1e9;
        assert!((55.0..57.0).contains(&big), "{big} GB");
        // quasi-Newton keeps no rows: a hundredth of it
        assert!(shape(200 * 200 * 200, false).bytes() as f64 / 1e9 < 0.5);
    }

    #[test]
    fn refuses_what_does_not_fit_and_names_the_remedies() {
        let s = shape(200 * 200 * 200, true);
        let e = check_against(&s, Some(22_000_000_000))
            .unwrap_err()
            .to_string();
        assert!(e.contains("8000000 samples"), "{e}");
        assert!(e.contains("quasi-newton"), "{e}");
        assert!(e.contains("22.0 GB available"), "{e}");
        assert!(check_against(&shape(1156, true), Some(22_000_000_000)).is_ok());
        assert!(check_against(&s, None).is_ok());
    }

    #[test]
    fn reads_mem_available() {
        let text = "MemTotal:       24000000 kB\nMemFree: 1 kB\nMemAvailable:   22000000 kB\n";
        assert_eq!(meminfo_available(text), Some(22_000_000 * 1024));
        assert_eq!(meminfo_available("MemTotal: 5 kB\n"), None);
    }
}
