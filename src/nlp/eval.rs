//! The error an evaluation callback returns: the point cannot be evaluated.

use std::sync::Arc;

/// A point at which the problem cannot be evaluated. The solver treats it like a failed
/// function evaluation (Ipopt cuts the step; SQP backs off along the line search). It may
/// carry the typed error that caused it (a sample whose simulation failed, say), reachable
/// through [`std::error::Error::source`] and [`EvalError::cause`].
#[derive(Debug, Clone, thiserror::Error)]
#[error("evaluation failed: {message}")]
pub struct EvalError {
    message: String,
    #[source]
    source: Option<Arc<dyn std::error::Error + Send + Sync>>,
}

impl EvalError {
    /// An evaluation error saying why.
    pub fn new(message: impl Into<String>) -> Self {
        EvalError {
            message: message.into(),
            source: None,
        }
    }

    /// An evaluation error caused by `source` (its text is the message).
    pub fn caused_by(source: impl std::error::Error + Send + Sync + 'static) -> Self {
        EvalError {
            message: source.to_string(),
            source: Some(Arc::new(source)),
        }
    }

    /// The same error with `context` before its message (the cause is kept).
    pub fn context(mut self, context: &str) -> Self {
        self.message = format!("{context}: {}", self.message);
        self
    }

    /// Why the point cannot be evaluated.
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The typed cause, if it is a `T`.
    pub fn cause<T: std::error::Error + 'static>(&self) -> Option<&T> {
        self.source.as_deref().and_then(|e| e.downcast_ref::<T>())
    }
}

impl PartialEq for EvalError {
    /// Two evaluation errors are equal when their messages are.
    fn eq(&self, other: &Self) -> bool {
        self.message == other.message
    }
}

/// Result of one evaluation callback.
pub type EvalResult<T = ()> = Result<T, EvalError>;
