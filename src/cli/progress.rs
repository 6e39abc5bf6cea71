//! Progress of long runs on the console: on a terminal, one status line redrawn in place (a
//! bar over the run's stages, the current stage, solver iteration, passes over the samples,
//! elapsed and estimated time left; cut to the terminal's width) with every finished stage
//! printed above it; otherwise one flushed line per finished stage, and a heartbeat line every
//! 30 s while a stage runs.
//! `quiet` prints nothing. "A terminal" means: stdout is one, `TERM` is not `dumb`, and no
//! MPI launcher started the process (OpenMPI gives its ranks a pseudo-terminal even when
//! `mpirun`'s own output goes to a file, so redraws would end up there).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use dmoc::moo::control::{Observer, Stage};
use dmoc::moo::FrontState;
use dmoc::Error;

/// Called with the front's state after every change (writes `front.json`, `front.csv`).
pub type SaveHook<'a> = Box<dyn FnMut(&FrontState) -> Result<(), Error> + 'a>;

pub struct Progress<'a> {
    tty: bool,
    quiet: bool,
    start: Instant,
    stage: Option<Stage>,
    stage_start: Instant,
    /// When the first unit of the run's stages began (estimates count from there).
    units_start: Option<(Instant, usize)>,
    iteration: usize,
    evaluations: usize,
    last_draw: Instant,
    last_heartbeat: Instant,
    /// Terminal width in characters.
    width: usize,
    save: Option<SaveHook<'a>>,
}

/// The terminal's width: `COLUMNS`, else `tput cols` (asked once), else 100.
fn terminal_width() -> usize {
    let from_env = std::env::var("COLUMNS")
        .ok()
        .and_then(|c| c.trim().parse::<usize>().ok());
    let from_tput = || {
        let o = std::process::Command::new("tput")
            .arg("cols")
            .stderr(std::process::Stdio::inherit())
            .output()
            .ok()?;
        String::from_utf8_lossy(&o.stdout)
            .trim()
            .parse::<usize>()
            .ok()
    };
    from_env.or_else(from_tput).unwrap_or(100).max(20)
}

/// Whether the status line may be redrawn in place (see the module docs).
fn redraws() -> bool {
    std::io::stdout().is_terminal()
        && std::env::var_os("TERM").is_none_or(|t| t != "dumb")
        && !dmoc::sampling::launched()
}

fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

impl<'a> Progress<'a> {
    pub fn new(quiet: bool) -> Self {
        let now = Instant::now();
        let tty = redraws();
        Progress {
            width: if tty && !quiet { terminal_width() } else { 100 },
            tty,
            quiet,
            start: now,
            stage: None,
            stage_start: now,
            units_start: None,
            iteration: 0,
            evaluations: 0,
            last_draw: now,
            last_heartbeat: now,
            save: None,
        }
    }

    pub fn with_save(mut self, save: SaveHook<'a>) -> Self {
        self.save = Some(save);
        self
    }

    /// Print a line (above the status line on a terminal).
    pub fn line(&mut self, text: &str) {
        if self.quiet {
            return;
        }
        let mut out = std::io::stdout().lock();
        if self.tty {
            let _ = write!(out, "\r\x1b[2K");
        }
        let _ = writeln!(
            out,
            "[{:>8}] {text}",
            clock(self.start.elapsed().as_secs_f64())
        );
        let _ = out.flush();
        drop(out);
        if self.tty {
            self.draw();
        }
    }

    /// Remove the status line (before the final summary).
    pub fn clear(&mut self) {
        if self.tty && !self.quiet {
            print!("\r\x1b[2K");
            let _ = std::io::stdout().flush();
        }
        self.stage = None;
    }

    fn estimate(&self) -> Option<f64> {
        let st = self.stage.as_ref()?;
        let (t0, u0) = self.units_start?;
        let done = st.unit.saturating_sub(u0) as f64;
        if done < 1.0 || st.units <= st.unit {
            return None;
        }
        let per = t0.elapsed().as_secs_f64() / done;
        Some(per * (st.units - st.unit) as f64 - self.stage_start.elapsed().as_secs_f64().min(per))
    }

    fn status(&self) -> Option<String> {
        let st = self.stage.as_ref()?;
        let mut s = String::new();
        if st.units > 1 {
            let w = 20;
            let k = (w * st.unit / st.units).min(w);
            s.push_str(&format!("[{}{}] ", "#".repeat(k), "-".repeat(w - k)));
        }
        s.push_str(&st.to_string());
        if self.iteration > 0 {
            s.push_str(&format!(" · it {}", self.iteration));
        }
        s.push_str(&format!(
            " · {} evals · {}",
            self.evaluations,
            clock(self.start.elapsed().as_secs_f64())
        ));
        if let Some(left) = self.estimate() {
            s.push_str(&format!(" · ~{} left", clock(left)));
        }
        Some(s)
    }

    fn draw(&mut self) {
        self.last_draw = Instant::now();
        let Some(s) = self.status() else { return };
        let s: String = s.chars().take(self.width - 1).collect();
        print!("\r\x1b[2K{s}");
        let _ = std::io::stdout().flush();
    }
}

impl Observer for Progress<'_> {
    fn begin(&mut self, stage: &Stage) {
        if self.units_start.is_none() && stage.units > 1 {
            self.units_start = Some((Instant::now(), stage.unit));
        }
        self.stage = Some(stage.clone());
        self.stage_start = Instant::now();
        self.last_heartbeat = Instant::now();
        self.iteration = 0;
        if self.tty && !self.quiet {
            self.draw();
        }
    }

    fn tick(&mut self, iteration: usize, evaluations: usize) {
        self.iteration = iteration;
        self.evaluations = evaluations;
        if self.quiet {
            return;
        }
        if self.tty {
            if self.last_draw.elapsed() > Duration::from_millis(100) {
                self.draw();
            }
        } else if self.last_heartbeat.elapsed() > Duration::from_secs(30) {
            self.last_heartbeat = Instant::now();
            if let Some(s) = self.status() {
                println!("[{:>8}] ... {s}", clock(self.start.elapsed().as_secs_f64()));
            }
        }
    }

    fn end(&mut self, line: &str) {
        self.line(line);
    }

    fn save(&mut self, state: &FrontState) -> Result<(), Error> {
        match &mut self.save {
            Some(f) => f(state),
            None => Ok(()),
        }
    }
}
