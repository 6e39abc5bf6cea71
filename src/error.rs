//! Typed errors of the library. How a solve *ended* is a [`crate::nlp::Status`], not an error;
//! these are the cases where no meaningful solve happened or user code misbehaved.

/// Errors raised by dmoc's library functions.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The problem's description is inconsistent (sizes, bounds, patterns).
    #[error("invalid problem: {0}")]
    InvalidProblem(String),

    /// A sparsity pattern refers to a position outside its matrix.
    #[error(
        "{what} sparsity entry {entry} at ({row}, {col}) is out of range for a {nrows}×{ncols} matrix"
    )]
    SparsityIndex {
        /// Which pattern (`jacobian`, `hessian`).
        what: &'static str,
        /// 0-based position of the entry in the pattern.
        entry: usize,
        /// The entry's row.
        row: usize,
        /// The entry's column.
        col: usize,
        /// Rows of the matrix.
        nrows: usize,
        /// Columns of the matrix.
        ncols: usize,
    },

    /// A slice had the wrong length.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    Dimension {
        /// The slice (`x0`, `lower bounds of x`, …).
        what: String,
        /// The length it must have.
        expected: usize,
        /// The length it had.
        got: usize,
    },

    /// A user callback panicked; the solve was stopped and the panic message kept.
    #[error("callback `{callback}` panicked: {message}")]
    CallbackPanic {
        /// The callback (`eval_f`, `eval_jac_g`, …).
        callback: &'static str,
        /// The panic's message.
        message: String,
    },

    /// A user callback returned NaN or ±∞.
    #[error("callback `{callback}` returned a non-finite value ({value}) at index {index}")]
    NonFinite {
        /// The callback.
        callback: &'static str,
        /// 0-based index of the first non-finite entry of its output.
        index: usize,
        /// That entry.
        value: f64,
    },

    /// An `[uncertainty]` specification is invalid.
    #[error(transparent)]
    Uncertainty(#[from] crate::uncertainty::UncertaintyError),

    /// A setting is out of its range.
    #[error(transparent)]
    Setting(#[from] crate::config::SettingError),

    /// An option name or value was rejected.
    #[error("invalid option `{name}`: {reason}")]
    InvalidOption {
        /// The option's name.
        name: String,
        /// Why it was rejected.
        reason: String,
    },

    /// Ipopt refused to create or run the problem.
    #[error("Ipopt: {0}")]
    Ipopt(String),

    /// An Ipopt solve was started from inside a callback of another Ipopt solve on the same
    /// thread. Ipopt 3.11.9 with MUMPS is not reentrant, so this is refused instead of
    /// deadlocking on the process-wide solve lock.
    #[error(
        "Ipopt was called from inside an Ipopt callback; nested Ipopt solves are not supported \
         (MUMPS is not reentrant): use the SQP solver for the inner problem"
    )]
    ReentrantIpopt,

    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// An input file was refused before it was parsed: not a regular file, over its size
    /// cap, unreadable or not UTF-8 ([`crate::input`]).
    #[error(transparent)]
    Input(#[from] crate::input::InputError),

    /// A file could not be parsed.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What is wrong, with its place in the file where known.
        message: String,
    },

    /// A problem evaluation failed outside a solve (e.g. in the derivative checker).
    #[error(transparent)]
    Eval(#[from] crate::nlp::EvalError),

    /// The simulation of a motion (the integrator) failed.
    #[error("simulation failed: {0}")]
    Simulation(#[source] crate::vi::SimError),

    /// The simulation of a sample failed: which sample, its parameters, the MPI rank.
    #[error("simulation failed: {0}")]
    Sample(#[source] crate::objectives::SampleError),

    /// A distributed (MPI) run could not start or a rank reported a failure.
    #[error("distributed run: {0}")]
    Distributed(String),

    /// The run's control (its deadline or a stop request) abandoned an evaluation that the
    /// run could not go on without (the deterministic point's, before anything was saved).
    #[error("the run stopped during an evaluation: {0}")]
    Stopped(crate::objectives::StopReason),

    /// The run would need more memory than the machine has (checked before it starts; the
    /// message gives the figures and the remedies).
    #[error("not enough memory: {0}")]
    Memory(String),
}

/// Library result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Panic payload to text.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}
