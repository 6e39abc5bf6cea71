//! The MPI side (feature `mpi`, OpenMPI through the `mpi` crate): start and end, the
//! commands rank 0 broadcasts, the parts the ranks send back, rank 0's [`Distributed`]
//! objectives and the serving ranks' loop.
//!
//! Every message is a length (one `u64` broadcast or sent first) and its bytes: a small JSON
//! header (commands, part headers; exact numbers thanks to serde_json's float round trip) and
//! a raw `f64` payload (controls, weights, coefficients, node sums, `Yⱼ`). Only the main thread
//! calls MPI (`MPI_THREAD_FUNNELED`; rayon's threads work inside a rank's block).
//!
//! # Waiting, deadlines and ranks that stop answering
//!
//! Nothing blocks inside MPI: commands go out as `MPI_Ibcast` and replies are looked for with
//! `MPI_Improbe`, both polled — yielding for the first [`SPIN`] of a wait, then sleeping
//! [`NAP`] between two polls, [`LONG_NAP`] once the wait is longer than [`LONG_WAIT`] — so a
//! waiting rank leaves its core to the working ones. Rank 0
//! waits for each reply (and for each broadcast to complete) at most
//!
//! ```text
//!   T = max(T_floor, TIMEOUT_FACTOR · t_max)      TIMEOUT_FACTOR = 10
//! ```
//!
//! from the moment it starts waiting, where `t_max` is the longest sweep of any rank so far,
//! rank 0's own block of the evaluation under way included (blocks are of equal size, so the
//! others should be done about when rank 0 is), and `T_floor` is [`DEFAULT_TIMEOUT_FLOOR_S`]
//! = 60 s or the seconds in the environment variable [`TIMEOUT_ENV`] (`DMOC_MPI_TIMEOUT_S`).
//! A rank that has not answered by then (stopped, hung) ends the run: rank 0 prints the
//! [`Unresponsive`] error naming it and calls `MPI_Abort` with [`EXIT_UNRESPONSIVE`] (the
//! launcher ends every rank, a stopped one too). The request under way cannot be abandoned
//! (MPI owns its buffer), so the process ends there; `front.json` was written after the last
//! finished point and holds the front so far. The serving ranks wait for the next command
//! without a deadline (when rank 0 dies, the launcher ends them).
//!
//! Each `Evaluate` carries the time left to the run's deadline: every rank abandons its block
//! there (and at its own SIGINT / SIGTERM flag, [`serve_with_stop`]), between two groups of
//! samples, and reports `SimError::Abandoned`; rank 0 abandons the solve under way.

use std::ops::Range;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use serde::{Deserialize, Serialize};

use super::groups::GROUP;
use super::tree::SplitObjectives;
use super::tree::{self, Node, Part};
use super::wire::{CommLog, Setup, SetupFn, WireProblem};
use crate::error::Error;
use crate::objectives::{
    Cancel, Evaluation, Level, LimitEvaluation, Measure, SampleError, SampleReport, StateLimits,
    SweepStats, UncertainObjectives,
};
use crate::uncertainty::Samples;
use crate::vi::SimError;

/// This process's MPI state: the universe (MPI is initialized once per process and finalized
/// by dropping it), the rank and the number of ranks, and the number of the latest command
/// (rank 0: sent, other ranks: received). Every reply carries the number of the command it
/// answers, so a reply that rank 0 did not collect (a panic in its own sweep, caught by the
/// solver's callback guard) is recognized as stale and dropped instead of being taken for the
/// next evaluation's. MPI is per process, so this is the one process-wide state of the
/// distributed runs (the other is Ipopt's solve lock).
struct World {
    universe: Universe,
    rank: usize,
    size: usize,
    seq: u64,
}

static WORLD: Mutex<Option<World>> = Mutex::new(None);

fn with_world<T>(f: impl FnOnce(Option<&mut World>) -> T) -> T {
    f(WORLD.lock().unwrap_or_else(|e| e.into_inner()).as_mut())
}

fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

/// Start MPI (once; later calls do nothing).
pub fn init() -> Result<(), Error> {
    let mut w = WORLD.lock().unwrap_or_else(|e| e.into_inner());
    if w.is_some() {
        return Ok(());
    }
    let (universe, _) = mpi::initialize_with_threading(Threading::Funneled).ok_or_else(|| {
        Error::Distributed("MPI could not be initialized (was it initialized before?)".into())
    })?;
    let c = universe.world();
    let (rank, size) = (c.rank() as usize, c.size() as usize);
    *w = Some(World {
        universe,
        rank,
        size,
        seq: 0,
    });
    Ok(())
}

fn running() -> bool {
    with_world(|w| w.is_some())
}

/// Number of ranks of the run (1 when MPI was not started).
pub fn ranks() -> usize {
    with_world(|w| w.map_or(1, |w| w.size))
}

/// This process's rank (0 when MPI was not started).
pub fn rank() -> usize {
    with_world(|w| w.map_or(0, |w| w.rank))
}

/// The number of the latest command.
fn seq() -> u64 {
    with_world(|w| w.map_or(0, |w| w.seq))
}

fn set_seq(seq: u64) {
    with_world(|w| {
        if let Some(w) = w {
            w.seq = seq;
        }
    })
}

/// End the run: rank 0 tells the serving ranks to stop, then MPI is finalized.
pub fn finish() {
    if !running() {
        return;
    }
    if rank() == 0 && ranks() > 1 {
        broadcast(&Command::Stop, &mut Vec::new());
    }
    // dropping the universe finalizes MPI
    let world = WORLD.lock().unwrap_or_else(|e| e.into_inner()).take();
    drop(world.map(|w| w.universe));
}

/// A protocol error: say it and end every rank (`MPI_Abort`).
fn abort(what: &str) -> ! {
    eprintln!("error: distributed run, rank {}: {what}", rank());
    world().abort(3)
}

/// The environment variable of the floor of the reply deadline (seconds).
pub const TIMEOUT_ENV: &str = "DMOC_MPI_TIMEOUT_S";

/// The floor of the reply deadline without [`TIMEOUT_ENV`] (s).
pub const DEFAULT_TIMEOUT_FLOOR_S: f64 = 60.0;

/// The reply deadline is at least this many times the longest sweep seen so far.
pub const TIMEOUT_FACTOR: f64 = 10.0;

/// The exit status of every rank when rank 0 gives up on a rank that does not answer
/// (`MPI_Abort`'s code, which `mpirun` passes on).
pub const EXIT_UNRESPONSIVE: i32 = 4;

/// A rank that did not answer rank 0 within the reply deadline (see the module docs): rank 0
/// says it and ends the run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "rank {rank} did not answer {what} within {limit_s:.1} s (the deadline is max({floor_s} s, \
     {TIMEOUT_FACTOR} × the longest sweep so far, {longest_s:.3} s); it is stopped, hung or far \
     slower than the others. The points finished so far are saved in front.json"
)]
pub struct Unresponsive {
    /// The rank that did not answer.
    pub rank: usize,
    /// What it did not answer (a command).
    pub what: String,
    /// How long rank 0 waited (s).
    pub limit_s: f64,
    /// The floor of the deadline (s, [`TIMEOUT_ENV`]).
    pub floor_s: f64,
    /// The longest sweep of any rank so far (s).
    pub longest_s: f64,
}

/// The floor of the reply deadline: [`TIMEOUT_ENV`] if set (a positive number of seconds),
/// else [`DEFAULT_TIMEOUT_FLOOR_S`].
pub fn timeout_floor() -> Result<f64, Error> {
    match std::env::var(TIMEOUT_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_TIMEOUT_FLOOR_S),
        Err(e) => Err(Error::Distributed(format!("{TIMEOUT_ENV}: {e}"))),
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && s > 0.0 && s <= 1e9 => Ok(s),
            _ => Err(Error::Distributed(format!(
                "{TIMEOUT_ENV} = `{v}`: expected a positive number of seconds (at most 1e9)"
            ))),
        },
    }
}

/// Rank 0 gives up on `u`: say why and end every rank (`MPI_Abort` with
/// [`EXIT_UNRESPONSIVE`]; the launcher ends a stopped rank too).
fn give_up(u: &Unresponsive) -> ! {
    eprintln!("error: {}", Error::Distributed(u.to_string()));
    world().abort(EXIT_UNRESPONSIVE)
}

/// Spin (yielding) this long before sleeping between polls.
const SPIN: Duration = Duration::from_millis(1);
/// The pause between two polls after [`SPIN`].
const NAP: Duration = Duration::from_millis(1);
/// After waiting this long, the pause is [`LONG_NAP`].
const LONG_WAIT: Duration = Duration::from_secs(1);
/// The pause between two polls after [`LONG_WAIT`] (a wait that long is not shortened
/// noticeably by polling faster).
const LONG_NAP: Duration = Duration::from_millis(10);

/// Poll `ready` until it gives a value or `limit` has passed since the call (`None`: wait
/// for ever): yielding for the first [`SPIN`], then sleeping [`NAP`] between polls
/// ([`LONG_NAP`] after [`LONG_WAIT`]), so a waiting rank leaves its core to the others.
fn poll<T>(limit: Option<Duration>, mut ready: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        if let Some(v) = ready() {
            return Some(v);
        }
        let waited = start.elapsed();
        if limit.is_some_and(|l| waited >= l) {
            return None;
        }
        if waited < SPIN {
            std::thread::yield_now();
        } else if waited < LONG_WAIT {
            std::thread::sleep(NAP);
        } else {
            std::thread::sleep(LONG_NAP);
        }
    }
}

/// Broadcast `buf` from rank 0 (`MPI_Ibcast`, polled; every rank calls it). When `limit`
/// passes first, rank 0 gives up with the error `on_timeout` describes (the process ends
/// there: a request under way cannot be left behind).
fn ibcast<B: BufferMut + ?Sized>(
    buf: &mut B,
    limit: Option<Duration>,
    on_timeout: &dyn Fn() -> Unresponsive,
) {
    let w = world();
    let root = w.process_at_rank(0);
    mpi::request::scope(|sc| {
        let mut req = Some(root.immediate_broadcast_into(sc, buf));
        let done = poll(limit, || match req.take().expect("pending").test() {
            Ok(_) => Some(()),
            Err(r) => {
                req = Some(r);
                None
            }
        });
        if done.is_none() {
            give_up(&on_timeout())
        }
    })
}

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Command {
    /// Build the objectives (the [`Setup`] in the header).
    Setup(Box<Setup>),
    /// Sweep your block at the controls in the payload (then the weights, if `weighted`);
    /// abandon it `stop_in_s` seconds from now (the run's deadline).
    Evaluate {
        level: u8,
        weighted: bool,
        measure: Measure,
        stop_in_s: Option<f64>,
    },
    /// The gradient pass of a non-mean measure, `cⱼ` of all samples in the payload.
    Gradient,
    /// Check your block's samples at the controls in the payload.
    Check,
    /// Drop the objectives.
    Release,
    /// End the run.
    Stop,
}

fn level_code(l: Level) -> u8 {
    match l {
        Level::Value => 0,
        Level::Gradient => 1,
        Level::GaussNewton => 2,
    }
}

fn level_of(c: u8) -> Level {
    match c {
        0 => Level::Value,
        1 => Level::Gradient,
        _ => Level::GaussNewton,
    }
}

/// Rank 0: broadcast a command and its payload, giving up (see [`Unresponsive`]) when it
/// does not complete within `limit` (it completes at once unless a rank stopped taking
/// part).
fn broadcast_within(cmd: &Command, payload: &mut [f64], limit: Duration, floor_s: f64) {
    let seq = seq() + 1;
    set_seq(seq);
    let mut head = serde_json::to_vec(&(seq, cmd)).expect("commands serialize");
    let timeout = || Unresponsive {
        rank: 1.min(ranks() - 1),
        what: if ranks() == 2 {
            format!("the broadcast of command {seq}")
        } else {
            format!(
                "the broadcast of command {seq} (one of ranks 1 … {}: a broadcast does not \
                     tell which)",
                ranks() - 1
            )
        },
        limit_s: limit.as_secs_f64(),
        floor_s,
        longest_s: 0.0,
    };
    let mut n = head.len() as u64;
    ibcast(&mut n, Some(limit), &timeout);
    ibcast(&mut head[..], Some(limit), &timeout);
    let mut n = payload.len() as u64;
    ibcast(&mut n, Some(limit), &timeout);
    ibcast(payload, Some(limit), &timeout);
}

/// Rank 0: broadcast a command and its payload (within the default deadline).
fn broadcast(cmd: &Command, payload: &mut [f64]) {
    let floor = timeout_floor().unwrap_or(DEFAULT_TIMEOUT_FLOOR_S);
    broadcast_within(cmd, payload, Duration::from_secs_f64(floor), floor);
}

/// A serving rank: the next command and its payload (waiting as long as rank 0 takes).
fn receive_command() -> (Command, Vec<f64>) {
    let never = || -> Unresponsive { unreachable!("no deadline") };
    let mut n = 0u64;
    ibcast(&mut n, None, &never);
    let mut head = vec![0u8; n as usize];
    ibcast(&mut head[..], None, &never);
    let mut n = 0u64;
    ibcast(&mut n, None, &never);
    let mut payload = vec![0.0; n as usize];
    ibcast(&mut payload[..], None, &never);
    match serde_json::from_slice::<(u64, Command)>(&head) {
        Ok((seq, c)) => {
            set_seq(seq);
            (c, payload)
        }
        Err(e) => abort(&format!("unreadable command from rank 0: {e}")),
    }
}

/// A part's header on the wire (integers only: every float, which may be NaN or ∞, goes in
/// the raw payload `[stats (8), error (5), compute_s, sums…, Y…]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PartHeader {
    groups: (usize, usize),
    level: Option<u8>,
    width: usize,
    nodes: Vec<Node>,
    error_sample: Option<usize>,
    sums: usize,
}

const STATS: usize = 8;
const ERROR: usize = 5;

fn put_stats(s: &SweepStats, out: &mut Vec<f64>) {
    let n = &s.newton;
    out.extend_from_slice(&[
        s.simulations as f64,
        s.steps as f64,
        s.continued as f64,
        n.iterations as f64,
        n.max_iterations as f64,
        n.max_residual,
        n.max_floor,
        n.floor_steps as f64,
    ]);
}

fn get_stats(v: &[f64]) -> SweepStats {
    let mut s = SweepStats {
        simulations: v[0] as usize,
        steps: v[1] as usize,
        continued: v[2] as usize,
        ..Default::default()
    };
    s.newton.iterations = v[3] as usize;
    s.newton.max_iterations = v[4] as usize;
    s.newton.max_residual = v[5];
    s.newton.max_floor = v[6];
    s.newton.floor_steps = v[7] as usize;
    s
}

fn put_error(e: Option<&SimError>, out: &mut Vec<f64>) {
    out.extend_from_slice(&match e {
        None => [-1.0, 0.0, 0.0, 0.0, 0.0],
        Some(SimError::NewtonFailed {
            step,
            iterations,
            residual,
        }) => [0.0, *step as f64, *iterations as f64, *residual, 0.0],
        Some(SimError::NoContinuation {
            step,
            iterations,
            contraction,
            residual,
        }) => [
            1.0,
            *step as f64,
            *iterations as f64,
            *contraction,
            *residual,
        ],
        Some(SimError::Singular { step }) => [2.0, *step as f64, 0.0, 0.0, 0.0],
        Some(SimError::NonFinite { step }) => [3.0, *step as f64, 0.0, 0.0, 0.0],
        Some(SimError::Abandoned) => [4.0, 0.0, 0.0, 0.0, 0.0],
    });
}

fn get_error(v: &[f64]) -> Option<SimError> {
    let step = v[1] as usize;
    match v[0] as i64 {
        0 => Some(SimError::NewtonFailed {
            step,
            iterations: v[2] as usize,
            residual: v[3],
        }),
        1 => Some(SimError::NoContinuation {
            step,
            iterations: v[2] as usize,
            contraction: v[3],
            residual: v[4],
        }),
        2 => Some(SimError::Singular { step }),
        3 => Some(SimError::NonFinite { step }),
        4 => Some(SimError::Abandoned),
        _ => None,
    }
}

/// A serving rank: a reply `(number of the command, body)` and its payload to rank 0.
fn send_to_root(body: &impl Serialize, payload: &[f64]) {
    let head = serde_json::to_vec(&(seq(), body)).expect("replies serialize");
    let w = world();
    let root = w.process_at_rank(0);
    root.send(&head[..]);
    root.send(payload);
}

fn send_part(part: &Part) {
    let head = PartHeader {
        groups: (part.groups.start, part.groups.end),
        level: part.level.map(level_code),
        width: part.width,
        nodes: part.nodes.clone(),
        error_sample: part.error.as_ref().map(|e| e.0),
        sums: part.sums.len(),
    };
    let mut payload = Vec::with_capacity(STATS + ERROR + 1 + part.sums.len() + part.y.len());
    put_stats(&part.stats, &mut payload);
    put_error(part.error.as_ref().map(|e| &e.1), &mut payload);
    payload.push(part.compute_s);
    payload.extend_from_slice(&part.sums);
    payload.extend_from_slice(&part.y);
    send_to_root(&head, &payload);
}

/// How long rank 0 waits for a reply, and what it says when one does not come.
#[derive(Debug, Clone, Copy)]
struct Wait {
    limit: Duration,
    floor_s: f64,
    longest_s: f64,
}

impl Wait {
    /// `max(floor, TIMEOUT_FACTOR × longest)`.
    fn new(floor_s: f64, longest_s: f64) -> Self {
        let s = floor_s.max(TIMEOUT_FACTOR * longest_s);
        Wait {
            limit: Duration::from_secs_f64(s.min(1e9)),
            floor_s,
            longest_s,
        }
    }
}

/// Rank 0: rank `r`'s reply to the latest command (older replies are dropped), within
/// `wait` (from the call; [`give_up`] after it).
fn receive_from<T: serde::de::DeserializeOwned>(
    r: usize,
    wait: Wait,
) -> Result<(T, Vec<f64>), Error> {
    let w = world();
    let p = w.process_at_rank(r as i32);
    let want = seq();
    let timeout = || Unresponsive {
        rank: r,
        what: format!("command {want}"),
        limit_s: wait.limit.as_secs_f64(),
        floor_s: wait.floor_s,
        longest_s: wait.longest_s,
    };
    let started = Instant::now();
    loop {
        let left = wait.limit.saturating_sub(started.elapsed());
        let Some(message) = poll(Some(left), || p.immediate_matched_probe()) else {
            give_up(&timeout())
        };
        let head = message.matched_receive_vec::<u8>().0;
        let left = wait.limit.saturating_sub(started.elapsed());
        let Some(message) = poll(Some(left), || p.immediate_matched_probe()) else {
            give_up(&timeout())
        };
        let payload = message.matched_receive_vec::<f64>().0;
        let bad = |e: serde_json::Error| {
            Error::Distributed(format!("unreadable reply from rank {r}: {e}"))
        };
        let (seq, _): (u64, serde::de::IgnoredAny) = serde_json::from_slice(&head).map_err(bad)?;
        if seq < want {
            continue;
        }
        if seq > want {
            return Err(Error::Distributed(format!(
                "rank {r} answered command {seq}, the latest is {want}"
            )));
        }
        let (_, body): (u64, T) = serde_json::from_slice(&head).map_err(bad)?;
        return Ok((body, payload));
    }
}

fn receive_part(r: usize, part: &mut Part, wait: Wait) -> Result<(), Error> {
    let (h, payload): (PartHeader, _) = receive_from(r, wait)?;
    let at = STATS + ERROR + 1;
    if at + h.sums > payload.len() {
        return Err(Error::Distributed(format!("short part from rank {r}")));
    }
    part.groups = h.groups.0..h.groups.1;
    part.level = h.level.map(level_of);
    part.width = h.width;
    part.nodes = h.nodes;
    part.stats = get_stats(&payload[..STATS]);
    part.error = match (h.error_sample, get_error(&payload[STATS..STATS + ERROR])) {
        (Some(j), Some(e)) => Some((j, e)),
        _ => None,
    };
    part.compute_s = payload[STATS + ERROR];
    part.sums.clear();
    part.sums.extend_from_slice(&payload[at..at + h.sums]);
    part.y.clear();
    part.y.extend_from_slice(&payload[at + h.sums..]);
    Ok(())
}

/// The samples of the groups `range`.
fn sample_range(range: &Range<usize>, ns: usize) -> Range<usize> {
    (range.start * GROUP).min(ns)..(range.end * GROUP).min(ns)
}

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Reply {
    Ready,
    Failed(String),
}

/// Rank 0's objectives of a distributed run: each evaluation is swept block by block by
/// every rank and put together here (see the module docs of [`super`]).
pub(super) struct Distributed<'a> {
    inner: Box<dyn SplitObjectives + 'a>,
    log: Arc<CommLog>,
    samples: &'a Samples,
    ranks: usize,
    groups: usize,
    measure: Measure,
    parts: Vec<Part>,
    all_y: Vec<f64>,
    coef: Vec<f64>,
    stats: SweepStats,
    /// When to abandon an evaluation (the run's deadline goes to every rank with each
    /// evaluation).
    cancel: Cancel,
    /// The floor of the reply deadline (s) and the longest sweep of any rank so far (s).
    floor_s: f64,
    longest_s: f64,
}

/// Rank 0 of a run of several ranks: the objectives evaluated by every rank (each rank builds
/// them from `problem`, the problem file of the run, and `samples`), their communication cost
/// added to `log`. Anywhere else: `inner` unchanged.
pub fn wrap<'a>(
    inner: Box<dyn SplitObjectives + 'a>,
    samples: &'a Samples,
    problem: Option<&WireProblem>,
    log: Arc<CommLog>,
) -> Result<Box<dyn UncertainObjectives + 'a>, Error> {
    if !running() || ranks() <= 1 || rank() != 0 {
        return Ok(inner);
    }
    let groups = inner.groups();
    let floor_s = timeout_floor()?;
    let setup = Setup {
        problem: problem.cloned(),
        samples: samples.clone(),
    };
    let wait = Wait::new(floor_s, 0.0);
    broadcast_within(
        &Command::Setup(Box::new(setup)),
        &mut Vec::new(),
        wait.limit,
        floor_s,
    );
    let mut failed = Vec::new();
    for r in 1..ranks() {
        match receive_from::<Reply>(r, wait) {
            Ok((Reply::Ready, _)) => {}
            Ok((Reply::Failed(m), _)) => failed.push(format!("rank {r}: {m}")),
            Err(e) => failed.push(format!("rank {r}: {e}")),
        }
    }
    if !failed.is_empty() {
        broadcast(&Command::Release, &mut Vec::new());
        return Err(Error::Distributed(format!(
            "the serving ranks could not set up the objectives: {}",
            failed.join("; ")
        )));
    }
    let ranks = ranks();
    let measure = inner.measure();
    Ok(Box::new(Distributed {
        inner,
        log,
        samples,
        ranks,
        groups,
        measure,
        parts: vec![Part::default(); ranks],
        all_y: Vec::new(),
        coef: Vec::new(),
        stats: SweepStats::default(),
        cancel: Cancel::default(),
        floor_s,
        longest_s: 0.0,
    }))
}

impl Distributed<'_> {
    /// How long to wait for a reply after rank 0's own part of it took `own_s`.
    fn wait(&self, own_s: f64) -> Wait {
        Wait::new(self.floor_s, self.longest_s.max(own_s))
    }

    /// Sweep rank 0's block and collect every other rank's part.
    fn gather(&mut self, local: impl FnOnce(&mut Self, &mut Part)) -> Result<f64, Error> {
        let mut own = std::mem::take(&mut self.parts[0]);
        local(self, &mut own);
        self.parts[0] = own;
        let mut slowest = self.parts[0].compute_s;
        let wait = self.wait(slowest);
        for r in 1..self.ranks {
            receive_part(r, &mut self.parts[r], wait)?;
            slowest = slowest.max(self.parts[r].compute_s);
        }
        if slowest.is_finite() {
            self.longest_s = self.longest_s.max(slowest);
        }
        Ok(slowest)
    }

    fn run(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        let started = Instant::now();
        let nu = self.inner.num_controls();
        assert_eq!(u.len(), nu, "control vector length");
        let mut payload = u.to_vec();
        if let Some(w) = weights {
            payload.extend_from_slice(w);
        }
        // the time left to the run's deadline: every rank abandons its block at it
        let stop_in_s = self
            .cancel
            .deadline
            .map(|d| d.saturating_duration_since(Instant::now()).as_secs_f64());
        let wait = self.wait(0.0);
        broadcast_within(
            &Command::Evaluate {
                level: level_code(level),
                weighted: weights.is_some(),
                measure: self.measure,
                stop_in_s,
            },
            &mut payload,
            wait.limit,
            self.floor_s,
        );
        let block = tree::block(self.groups, 0, self.ranks);
        let mut compute = self
            .gather(|s, part| s.inner.sweep(u, level, weights, block.clone(), part))
            .unwrap_or_else(|e| abort(&e.to_string()));
        let mut stats = self.inner.predictor_stats();
        for p in &self.parts {
            stats.merge(&p.stats);
        }
        self.stats = stats;
        let level = self.parts[0].level.expect("swept");
        tree::effort(self.inner.step(), u, out);
        out.level = level;
        // the first failed sample, as one process would report it
        if let Some((r, (sample, error))) = self
            .parts
            .iter()
            .enumerate()
            .filter_map(|(r, p)| p.error.clone().map(|e| (r, e)))
            .min_by_key(|(_, (j, _))| *j)
        {
            self.log.add(started.elapsed().as_secs_f64(), compute);
            return Err(SampleError {
                sample,
                params: self.inner.sample_params(sample),
                error,
                rank: Some(r),
            });
        }
        if self.parts[0].width == 0 {
            // a non-mean measure: M(Y₁ … Y_n) here, then Σ cⱼ∇Yⱼ by every rank
            self.all_y.clear();
            for p in &self.parts {
                self.all_y.extend_from_slice(&p.y);
            }
            let ns = self.samples.len();
            if self.all_y.len() != ns {
                abort(&format!(
                    "{} of {ns} sample values came back",
                    self.all_y.len()
                ));
            }
            self.coef.resize(ns, 0.0);
            let grad = level >= Level::Gradient;
            let coef = grad.then_some(self.coef.as_mut_slice());
            out.miss = self
                .measure
                .evaluate(&self.all_y, &self.samples.weights, coef);
            if grad {
                let mut c = self.coef.clone();
                broadcast(&Command::Gradient, &mut c);
                let own = sample_range(&block, ns);
                compute += self
                    .gather(|s, part| s.inner.gradient_sweep(&c[own], part))
                    .unwrap_or_else(|e| abort(&e.to_string()));
                let nodes: Vec<(Node, &[f64])> =
                    self.parts.iter().flat_map(|p| p.node_slices()).collect();
                tree::combine(self.groups, nu, &nodes, &mut out.grad_miss)
                    .unwrap_or_else(|e| abort(&e.to_string()));
            }
        } else {
            let parts: Vec<&Part> = self.parts.iter().collect();
            tree::finish_sums(self.groups, &parts, out).unwrap_or_else(|e| abort(&e.to_string()));
        }
        self.log.add(started.elapsed().as_secs_f64(), compute);
        Ok(())
    }
}

impl Drop for Distributed<'_> {
    fn drop(&mut self) {
        if running() {
            broadcast(&Command::Release, &mut Vec::new());
        }
    }
}

impl UncertainObjectives for Distributed<'_> {
    fn num_controls(&self) -> usize {
        self.inner.num_controls()
    }

    fn num_samples(&self) -> usize {
        self.inner.num_samples()
    }

    fn step(&self) -> f64 {
        self.inner.step()
    }

    fn measure(&self) -> Measure {
        self.measure
    }

    fn set_measure(&mut self, measure: Measure) {
        self.measure = measure;
        self.inner.set_measure(measure);
    }

    fn set_cancel(&mut self, cancel: Cancel) {
        self.inner.set_cancel(cancel.clone());
        self.cancel = cancel;
    }

    fn state_limits(&self) -> Option<&StateLimits> {
        self.inner.state_limits()
    }

    /// On rank 0 alone (its objectives hold every sample), in its threads: the same bits as
    /// one process.
    fn evaluate_limits(
        &mut self,
        u: &[f64],
        gradient: bool,
        out: &mut LimitEvaluation,
    ) -> Result<(), SampleError> {
        self.inner.evaluate_limits(u, gradient, out)
    }

    fn evaluate_limit_rows(
        &mut self,
        u: &[f64],
        gradients: crate::objectives::limits::RowGradients,
        out: &mut crate::objectives::limits::LimitRows,
    ) -> Result<(), SampleError> {
        self.inner.evaluate_limit_rows(u, gradients, out)
    }

    fn evaluate(
        &mut self,
        u: &[f64],
        level: Level,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        self.run(u, level, None, out)
    }

    fn evaluate_weighted(
        &mut self,
        u: &[f64],
        level: Level,
        weights: &[f64],
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        assert_eq!(weights.len(), self.samples.len());
        assert!(
            weights.iter().all(|w| *w >= 0.0),
            "weighted evaluation needs cⱼ ≥ 0"
        );
        self.run(u, level, Some(weights), out)
    }

    fn coefficients(&self) -> &[f64] {
        if self.measure == Measure::Mean {
            &[]
        } else {
            &self.coef
        }
    }

    fn last_stats(&self) -> SweepStats {
        self.stats
    }

    fn check_samples(&mut self, u: &[f64]) -> Vec<SampleReport> {
        let mut payload = u.to_vec();
        broadcast_within(
            &Command::Check,
            &mut payload,
            self.wait(0.0).limit,
            self.floor_s,
        );
        let ns = self.samples.len();
        let own = sample_range(&tree::block(self.groups, 0, self.ranks), ns);
        let started = Instant::now();
        let mut all = self.inner.check_range(u, own);
        let wait = self.wait(started.elapsed().as_secs_f64());
        for r in 1..self.ranks {
            let (heads, payload): (Vec<(usize, bool, usize)>, _) =
                receive_from(r, wait).unwrap_or_else(|e| abort(&e.to_string()));
            let mut at = 0;
            let p = &self.inner;
            for (sample, continued, n) in heads {
                let v = payload
                    .get(at..at + STATS + ERROR + 2 * n)
                    .unwrap_or_else(|| abort(&format!("short sample reports from rank {r}")));
                at += STATS + ERROR + 2 * n;
                let tail = &v[STATS + ERROR..];
                all.push(SampleReport {
                    sample,
                    params: p.sample_params(sample),
                    result: get_error(&v[STATS..STATS + ERROR]).map_or(Ok(()), Err),
                    continued,
                    stats: get_stats(&v[..STATS]),
                    q_final: tail[..n].to_vec(),
                    qdot_final: tail[n..].to_vec(),
                });
            }
        }
        all
    }
}

/// A serving rank (not rank 0): build the objectives of every [`Setup`] rank 0 sends through
/// `setup` (which calls its second argument with them) and evaluate its block of them until
/// rank 0 ends the run.
pub fn serve(setup: &mut SetupFn<'_>) -> Result<(), Error> {
    serve_with_stop(setup, None)
}

/// [`serve`], abandoning a sweep when `stop` is set (this rank's own SIGINT / SIGTERM flag;
/// the run's deadline comes from rank 0 with every evaluation).
pub fn serve_with_stop(
    setup: &mut SetupFn<'_>,
    stop: Option<Arc<AtomicBool>>,
) -> Result<(), Error> {
    if !running() {
        init()?;
    }
    let flag = stop;
    loop {
        match receive_command() {
            (Command::Setup(s), _) => {
                let mut stop = false;
                let mut served = false;
                let r = setup(&s, &mut |obj| {
                    served = true;
                    stop = service(obj, &s.samples, &flag);
                });
                if let Err(m) = r {
                    if !served {
                        reply(&Reply::Failed(m.to_string()));
                    }
                }
                if stop {
                    return Ok(());
                }
            }
            (Command::Stop, _) => return Ok(()),
            // after a failed setup
            (Command::Release, _) => {}
            (c, _) => abort(&format!("command {c:?} without objectives")),
        }
    }
}

fn reply(r: &Reply) {
    send_to_root(r, &[]);
}

/// Serve one set of objectives; `true` when rank 0 ended the run.
fn service(
    obj: &mut dyn SplitObjectives,
    samples: &Samples,
    stop: &Option<Arc<AtomicBool>>,
) -> bool {
    let groups = obj.groups();
    if obj.num_samples() != samples.len() {
        reply(&Reply::Failed("sample count differs from rank 0's".into()));
        return false;
    }
    reply(&Reply::Ready);
    let block = tree::block(groups, rank(), ranks());
    let own = sample_range(&block, samples.len());
    let nu = obj.num_controls();
    let mut part = Part::default();
    loop {
        let (cmd, payload) = receive_command();
        match cmd {
            Command::Evaluate {
                level,
                weighted,
                measure,
                stop_in_s,
            } => {
                if obj.measure() != measure {
                    obj.set_measure(measure);
                }
                let deadline = stop_in_s
                    .filter(|s| s.is_finite())
                    .map(|s| Instant::now() + Duration::from_secs_f64(s.clamp(0.0, 1e9)));
                obj.set_cancel(Cancel {
                    stop: stop.clone(),
                    deadline,
                });
                if payload.len() < nu {
                    abort("short evaluation command");
                }
                let (u, w) = payload.split_at(nu);
                let w = weighted.then_some(w);
                obj.sweep(u, level_of(level), w, block.clone(), &mut part);
                send_part(&part);
            }
            Command::Gradient => {
                if payload.len() != samples.len() {
                    abort("gradient pass with the wrong number of coefficients");
                }
                obj.gradient_sweep(&payload[own.clone()], &mut part);
                send_part(&part);
            }
            Command::Check => {
                if payload.len() != nu {
                    abort("check command with the wrong number of controls");
                }
                let reports = obj.check_range(&payload, own.clone());
                let heads: Vec<(usize, bool, usize)> = reports
                    .iter()
                    .map(|r| (r.sample, r.continued, r.q_final.len()))
                    .collect();
                let mut out = Vec::new();
                for r in &reports {
                    put_stats(&r.stats, &mut out);
                    put_error(r.result.as_ref().err(), &mut out);
                    out.extend_from_slice(&r.q_final);
                    out.extend_from_slice(&r.qdot_final);
                }
                send_to_root(&heads, &out);
            }
            Command::Release => return false,
            Command::Stop => return true,
            Command::Setup(_) => abort("a second setup before the release of the first"),
        }
    }
}
