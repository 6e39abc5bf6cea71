//! The error an evaluation callback returns: the point cannot be evaluated.

/// A point at which the problem cannot be evaluated. The solver treats it like a failed
/// function evaluation (Ipopt cuts the step; SQP backs off along the line search).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("evaluation failed: {0}")]
pub struct EvalError(pub String);

/// Result of one evaluation callback.
pub type EvalResult<T = ()> = Result<T, EvalError>;
