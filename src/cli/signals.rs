//! SIGINT and SIGTERM: either a flag that long runs check to stop cleanly (the first signal;
//! a second one ends the process at once), or an immediate exit, both with the shell's status
//! `128 + signal` (130 for SIGINT, 143 for SIGTERM).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;

/// The stop flag set by the first SIGINT / SIGTERM, and which signal it was.
#[derive(Clone)]
pub struct Signals {
    pub flag: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
}

impl Signals {
    /// Handlers that set the flag (a second signal exits at once with `128 + signal`).
    pub fn cooperative() -> anyhow::Result<Self> {
        let s = Signals {
            flag: Arc::new(AtomicBool::new(false)),
            which: Arc::new(AtomicUsize::new(0)),
        };
        for sig in [SIGINT, SIGTERM] {
            // registered first, so it sees the flag as the previous signal left it
            flag::register_conditional_shutdown(sig, 128 + sig, s.flag.clone())?;
            flag::register_usize(sig, s.which.clone(), sig as usize)?;
            flag::register(sig, s.flag.clone())?;
        }
        Ok(s)
    }

    /// Handlers that end the process at once with `128 + signal` (for subcommands without
    /// anything to save).
    pub fn immediate() -> anyhow::Result<()> {
        let always = Arc::new(AtomicBool::new(true));
        for sig in [SIGINT, SIGTERM] {
            flag::register_conditional_shutdown(sig, 128 + sig, always.clone())?;
        }
        Ok(())
    }

    /// `128 + signal` of the signal received (130 for SIGINT, 143 for SIGTERM), if any.
    pub fn exit_code(&self) -> Option<u8> {
        match self.which.load(Ordering::Relaxed) {
            0 => None,
            s => Some(128 + s as u8),
        }
    }

    /// The signal's name, for messages.
    pub fn name(&self) -> &'static str {
        match self.which.load(Ordering::Relaxed) as i32 {
            SIGINT => "SIGINT",
            SIGTERM => "SIGTERM",
            _ => "a signal",
        }
    }
}
