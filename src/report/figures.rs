//! The figures of the paper's section V as SVG files, drawn from a computed front
//! ([`FrontState`]) and the problem file it was computed for. `dmoc pareto` writes them next to
//! `front.json` ([`write_all`]).
//!
//! | file | content | paper |
//! | --- | --- | --- |
//! | `fig1_probability.svg` | weight `P` of every grid cell over the two uncertain components (`L₁`, `L₂`), colour-coded, with a colour scale | Fig. 1 right |
//! | `fig2_final_states_deterministic.svg` | final tip positions (left) and tip velocities (right) of all samples under the deterministic DMOC control, coloured by `P`, goal `q_ref` / `v_ref` marked | Fig. 2 |
//! | `fig3_front.svg` | the front, `J₁` (control effort) against `J₂` (mean squared terminal miss), as line and points; the deterministic solution as a blue cross; PP1–PP3 marked | Fig. 3 left |
//! | `fig3_trajectories.svg` | tip coordinates over time for PP1–PP3 at the nominal lengths (`x` solid, `y` dashed, one colour per point) | Fig. 3 right |
//! | `fig4_final_clouds.svg` | final tip positions (left column) and velocities (right column) of all samples for PP1 (a, b), PP2 (c, d) and PP3 (e, f), coloured by `P`, on common axes per column | Fig. 4 |
//! | `fig5_controls.svg` | the controls `u(t)` of PP1–PP3 and of the deterministic solution (grey), piecewise constant over the intervals, one panel per control, their bounds dashed | — |
//!
//! Colours follow the paper: PP1 red, PP2 green, PP3 magenta, the deterministic point blue.
//! The sample clouds are drawn in order of increasing probability (the likeliest on top) with
//! one colour scale per figure, `0 … max P`.
//!
//! Figure 1 shows the weights of the grid nodes (the paper's `P_kl`, its eq. 10), each as a
//! cell centred at its node and reaching halfway to the neighbouring nodes; it is only written
//! when the problem has exactly two uncertain components.
//!
//! Systems without an end effector (any `lagrangian` system) get the same figures in their
//! own terms: the clouds show the terminal residual components in pairs `(r₀, r₁), (r₂, r₃),
//! …` with the goal at the origin, and figure 3 right shows every coordinate over time (one
//! panel per coordinate, its position limits dashed where it has them). The figures draw what
//! they are given ([`FigureData`], computed by
//! [`crate::Problem::figure_data`]); nothing is simulated here.
//!
//! PP1–PP3 are chosen by [`marked_points`]:
//! - **PP1**: among the front points that dominate the deterministic point (no worse in both
//!   objectives), the one closest to it in normalized objective space (`J / J(u_det)`); if none
//!   dominates it, the closest front point. (The paper: "dominated by a less expensive control
//!   belonging to the closest point on the Pareto front".)
//! - **PP3**: the point of highest control effort (the high-effort end of the front).
//! - **PP2**: the point strictly between PP1 and PP3 (in effort) closest to the middle of the
//!   front between them, measured by arc length in normalized objective space.

use std::error::Error as StdError;
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::Error;
use crate::moo::FrontState;
use crate::uncertainty::Samples;

/// File name of figure 1 (probability of the grid cells).
pub const FIG1: &str = "fig1_probability.svg";
/// File name of figure 2 (final states under the deterministic control).
pub const FIG2: &str = "fig2_final_states_deterministic.svg";
/// File name of figure 3 left (the front).
pub const FIG3_FRONT: &str = "fig3_front.svg";
/// File name of figure 3 right (nominal tip trajectories of PP1–PP3).
pub const FIG3_TRAJECTORIES: &str = "fig3_trajectories.svg";
/// File name of figure 4 (final-state clouds of PP1–PP3).
pub const FIG4: &str = "fig4_final_clouds.svg";
/// File name of figure 5 (the controls of PP1–PP3 over time, with their bounds).
pub const FIG5: &str = "fig5_controls.svg";
/// Colour of the deterministic solution's controls.
const DET_CONTROL_COLOUR: RGBColor = RGBColor(140, 140, 140);

/// Colours of PP1, PP2, PP3 (red, green, magenta as in the paper).
const PP_COLOURS: [RGBColor; 3] = [
    RGBColor(220, 0, 0),
    RGBColor(0, 150, 0),
    RGBColor(200, 0, 200),
];
/// Colour of the deterministic solution.
const DET_COLOUR: RGBColor = RGBColor(0, 0, 230);
const FONT: &str = "sans-serif";

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult<T = ()> = Result<T, Box<dyn StdError>>;

/// Indices into `state.points` of PP1, PP2 and PP3 (see the module docs for the rule), or
/// `None` for a front without points. With fewer than three points, or no point of more effort
/// than PP1, some of the three coincide.
pub fn marked_points(state: &FrontState) -> Option<[usize; 3]> {
    if state.points.is_empty() {
        return None;
    }
    let norm = state.normalization;
    let s: Vec<[f64; 2]> = state
        .points
        .iter()
        .map(|p| norm.apply([p.j1, p.j2]))
        .collect();
    let det = &state.deterministic;
    let s_det = norm.apply([det.j1, det.j2]);
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let closest = |candidates: &mut dyn Iterator<Item = usize>| {
        candidates.min_by(|&a, &b| dist(s[a], s_det).total_cmp(&dist(s[b], s_det)))
    };
    let dominating = |&i: &usize| state.points[i].j1 <= det.j1 && state.points[i].j2 <= det.j2;
    let n = state.points.len();
    let pp1 = closest(&mut (0..n).filter(dominating)).or(closest(&mut (0..n)))?;
    // order along the front by effort
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| state.points[a].j1.total_cmp(&state.points[b].j1));
    let pp3 = *order.last()?;
    let start = order.iter().position(|&i| i == pp1)?;
    let end = order.len() - 1;
    // arc length from PP1 along the effort-ordered points
    let mut arc = vec![0.0; order.len()];
    for k in start + 1..=end {
        arc[k] = arc[k - 1] + dist(s[order[k - 1]], s[order[k]]);
    }
    let middle = 0.5 * arc[end];
    let inner = if end > start + 1 {
        start + 1..end
    } else {
        start..end + 1
    };
    let pp2 = inner
        .min_by(|&a, &b| (arc[a] - middle).abs().total_cmp(&(arc[b] - middle).abs()))
        .map(|k| order[k])?;
    Some([pp1, pp2, pp3])
}

/// One cloud panel's meaning: what it shows, its axis labels and the goal point.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelSpec {
    /// What the panel shows, in the panel titles (`"tip positions"`, `"residual (q0, q1)"`).
    pub what: String,
    /// The x and y axis labels, with units (`"tip x (m)"`).
    pub labels: [String; 2],
    /// The point the task asks for, marked in the panel (NaN entries: none).
    pub goal: [f64; 2],
}

/// The final states of every sample under one control sequence, one point list per panel
/// (in sample order).
#[derive(Debug, Clone, PartialEq)]
pub struct Cloud {
    /// `panels[k][j]`: sample `j`'s point in panel `k` (the panels of [`FigureData::panels`]).
    pub panels: Vec<Vec<[f64; 2]>>,
}

/// A motion over time: `values[k][c]` is curve `c` at time `t[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Node times `t_k` (s).
    pub t: Vec<f64>,
    /// `values[k][c]`: curve `c` at `t[k]` (in the units of [`FigureData::trajectory_axis`]).
    pub values: Vec<Vec<f64>>,
}

/// Everything the figures show besides the front itself.
#[derive(Debug, Clone)]
pub struct FigureData {
    /// The samples of the front (figure 1's grid-cell probabilities and the weights of the
    /// clouds' points).
    pub samples: Samples,
    /// PP1–PP3 (indices into the front's points, see [`marked_points`]).
    pub marked: [usize; 3],
    /// The panels of the final-state clouds (figures 2 and 4), one per pair of shown values.
    pub panels: Vec<PanelSpec>,
    /// Final states under the deterministic control.
    pub deterministic: Cloud,
    /// Final states of PP1–PP3.
    pub clouds: Vec<Cloud>,
    /// Axis label of the motions' values.
    pub trajectory_axis: String,
    /// Names of the curves of the motions (tip x and y, or the coordinates).
    pub trajectory_names: Vec<String>,
    /// Goal value of each curve at `t_f`, where there is one.
    pub trajectory_goals: Vec<Option<f64>>,
    /// Nominal motions of PP1–PP3.
    pub motions: Vec<Series>,
    /// Final time `t_f` (s), the right end of the motions' time axis.
    pub t_final: f64,
    /// The limits `(lower, upper)` of each curve of the motions (`±∞`: none), drawn dashed.
    pub trajectory_limits: Vec<(f64, f64)>,
    /// Controls of PP1–PP3: `values[k][c]`, control `c` on `[t[k], t[k + 1])` (`t` has the
    /// `K + 1` node times).
    pub controls: Vec<Series>,
    /// The deterministic solution's controls (drawn for comparison).
    pub deterministic_controls: Series,
    /// Names of the controls with their units (`"u1 (N m)"`).
    pub control_names: Vec<String>,
    /// Bounds `(lower, upper)` of each control (`±∞`: none), drawn dashed.
    pub control_bounds: Vec<(f64, f64)>,
}

/// Write all figures for `state` from `data` into `out`; returns the files written.
pub fn write_all(state: &FrontState, data: &FigureData, out: &Path) -> Result<Vec<PathBuf>, Error> {
    let weights = Weights::new(&data.samples);
    let mut files = Vec::new();
    if data.samples.names.len() == 2 {
        files.push(render(&out.join(FIG1), (700, 600), |a| {
            fig1(a, &data.samples, &weights)
        })?);
    }
    let np = data.panels.len().max(1);
    files.push(render(
        &out.join(FIG2),
        (120 + 515 * np as u32, 520),
        |a| fig2(a, data, &weights),
    )?);
    files.push(render(&out.join(FIG3_FRONT), (800, 600), |a| {
        fig3_front(a, state, &data.marked)
    })?);
    let nc = data.trajectory_names.len();
    let size = if nc <= 2 {
        (800, 600)
    } else {
        (900, 60 + 300 * nc.div_ceil(2) as u32)
    };
    files.push(render(&out.join(FIG3_TRAJECTORIES), size, |a| {
        fig3_trajectories(a, data)
    })?);
    files.push(render(
        &out.join(FIG4),
        (120 + 440 * np as u32, 1250),
        |a| fig4(a, data, &weights),
    )?);
    let nu = data.control_names.len();
    let size = if nu <= 1 {
        (800, 560)
    } else {
        (900, 60 + 300 * nu.div_ceil(2) as u32)
    };
    files.push(render(&out.join(FIG5), size, |a| fig5_controls(a, data))?);
    Ok(files)
}

/// Draw into an SVG of `size` pixels and write it to `path` atomically.
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<PathBuf, Error> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(Into::into)
            .and_then(|_| draw(&root))
            .and_then(|_| root.present().map_err(Into::into))
            .map_err(|e| Error::Io {
                path: path.display().to_string(),
                source: std::io::Error::other(e.to_string()),
            })?;
    }
    super::write_atomic(path, svg.as_bytes())?;
    Ok(path.to_path_buf())
}

/// Sample weights with the drawing order (increasing weight) and the colour scale.
struct Weights<'a> {
    w: &'a [f64],
    order: Vec<usize>,
    max: f64,
}

impl<'a> Weights<'a> {
    fn new(samples: &'a Samples) -> Self {
        let w = &samples.weights[..];
        let mut order: Vec<usize> = (0..w.len()).collect();
        order.sort_by(|&a, &b| w[a].total_cmp(&w[b]));
        let max = w.iter().copied().fold(0.0, f64::max);
        Weights {
            w,
            order,
            max: if max > 0.0 { max } else { 1.0 },
        }
    }

    fn colour(&self, p: f64) -> RGBColor {
        viridis(p / self.max)
    }
}

/// The viridis colour map at `t ∈ [0, 1]` (linear between nine anchors of matplotlib's map).
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let x = t.clamp(0.0, 1.0) * (ANCHORS.len() - 1) as f64;
    let k = (x.floor() as usize).min(ANCHORS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (ANCHORS[k], ANCHORS[k + 1]);
    let mix = |u: u8, v: u8| (f64::from(u) + f * (f64::from(v) - f64::from(u))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A padded axis range covering `values`.
fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let width = (hi - lo).max(1e-9 * lo.abs().max(hi.abs())).max(1e-12);
    (lo - pad * width, hi + pad * width)
}

/// `r` extended to each finite limit of `limits` that lies within one width of `r` (a limit
/// the motion comes near is shown; one far away would squeeze the motion flat).
fn with_limits(r: (f64, f64), limits: (f64, f64)) -> (f64, f64) {
    let w = r.1 - r.0;
    let near = |v: f64| v.is_finite() && v > r.0 - w && v < r.1 + w;
    let (mut lo, mut hi) = r;
    for v in [limits.0, limits.1].into_iter().filter(|v| near(*v)) {
        (lo, hi) = (lo.min(v - 0.05 * w), hi.max(v + 0.05 * w));
    }
    (lo, hi)
}

/// No limits: `(−∞, ∞)`.
const FREE: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// The finite limits of `limits` that are inside the chart's y range `y` as dashed black lines
/// over `[0, t_final]`, labelled once; whether any was drawn.
fn limit_lines(
    chart: &mut Chart,
    limits: (f64, f64),
    y: (f64, f64),
    t_final: f64,
    label: &str,
) -> DrawResult<bool> {
    let mut labelled = false;
    for v in [limits.0, limits.1] {
        if !(v.is_finite() && v >= y.0 && v <= y.1) {
            continue;
        }
        let line = DashedLineSeries::new([(0.0, v), (t_final, v)], 6, 4, BLACK.stroke_width(1));
        let drawn = chart.draw_series(line)?;
        if !labelled {
            drawn
                .label(label)
                .legend(|(x, y)| PathElement::new([(x, y), (x + 8, y)], BLACK));
            labelled = true;
        }
    }
    Ok(labelled)
}

/// `r` extended upwards by `fraction` of its width (room for a legend above the data).
fn headroom(r: (f64, f64), fraction: f64) -> (f64, f64) {
    (r.0, r.1 + fraction * (r.1 - r.0))
}

/// A padded 2-d box covering `points`.
fn bounds<'p>(points: impl Iterator<Item = &'p [f64; 2]> + Clone) -> [(f64, f64); 2] {
    [
        range(points.clone().map(|p| p[0]), 0.08),
        range(points.map(|p| p[1]), 0.08),
    ]
}

/// Tick labels with as many decimals as the tick spacing of `r` needs.
fn tick_format(r: (f64, f64)) -> impl Fn(&f64) -> String {
    let step = (r.1 - r.0) / 8.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    let scientific = r.0.abs().max(r.1.abs()) < 1e-3;
    move |v: &f64| {
        let text = if scientific {
            format!("{v:.1e}")
        } else {
            format!("{v:.decimals$}")
        };
        // no "-0.00" for a tick at zero
        match text.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => text,
        }
    }
}

/// A chart with title, axis labels and formatted ticks on `area`.
fn chart<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    labels: (&str, &str),
    [x, y]: [(f64, f64); 2],
) -> DrawResult<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(12)
        .margin_right(24)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    let (fx, fy) = (tick_format(x), tick_format(y));
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .x_desc(labels.0)
        .y_desc(labels.1)
        .x_labels(6)
        .y_labels(8)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    Ok(chart)
}

/// Legend box in the upper right corner.
fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, position: SeriesLabelPosition) -> DrawResult {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .draw()?;
    Ok(())
}

/// A vertical colour scale `0 … max P` on `area`.
fn colour_bar(area: &Area, weights: &Weights) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .caption("P", (FONT, 16))
        .margin_top(40)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, 0.0..weights.max)?;
    let fy = tick_format((0.0, weights.max));
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(8)
        .y_label_formatter(&fy)
        .label_style((FONT, 14))
        .draw()?;
    let steps = 100;
    chart.draw_series((0..steps).map(|k| {
        let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
        Rectangle::new(
            [(0.0, a * weights.max), (1.0, b * weights.max)],
            weights.colour(a * weights.max).filled(),
        )
    }))?;
    Ok(())
}

/// Split off a colour bar on the right of `area`; returns the rest.
fn with_colour_bar<'b>(area: &Area<'b>, weights: &Weights) -> DrawResult<Area<'b>> {
    let (w, _) = area.dim_in_pixel();
    let (main, bar) = area.split_horizontally(w.saturating_sub(120));
    colour_bar(&bar, weights)?;
    Ok(main)
}

/// The weight of every grid cell, coloured (paper's Fig. 1 right).
fn fig1(area: &Area, samples: &Samples, weights: &Weights) -> DrawResult {
    let main = with_colour_bar(area, weights)?;
    let axes: Vec<Vec<f64>> = (0..2)
        .map(|c| {
            let mut v: Vec<f64> = samples.coords.iter().map(|x| x[c]).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        })
        .collect();
    // cell of a node: halfway to its neighbours (a half spacing beyond the ends)
    let cell = |axis: &[f64], x: f64| -> (f64, f64) {
        let k = axis.partition_point(|&a| a < x);
        let spacing = if axis.len() > 1 {
            (axis[axis.len() - 1] - axis[0]) / (axis.len() - 1) as f64
        } else {
            1e-3 * x.abs().max(1.0)
        };
        let lo = if k > 0 {
            0.5 * (axis[k - 1] + x)
        } else {
            x - 0.5 * spacing
        };
        let hi = if k + 1 < axis.len() {
            0.5 * (axis[k + 1] + x)
        } else {
            x + 0.5 * spacing
        };
        (lo, hi)
    };
    let extent = |c: usize| {
        let (a, b) = (axes[c][0], axes[c][axes[c].len() - 1]);
        (cell(&axes[c], a).0, cell(&axes[c], b).1)
    };
    let title = format!(
        "Probability P of the grid cells ({} × {} nodes)",
        axes[0].len(),
        axes[1].len()
    );
    let names = (samples.names[0].as_str(), samples.names[1].as_str());
    let mut chart = chart(&main, &title, names, [extent(0), extent(1)])?;
    chart.draw_series(samples.coords.iter().zip(weights.w).map(|(x, &p)| {
        let (x0, x1) = cell(&axes[0], x[0]);
        let (y0, y1) = cell(&axes[1], x[1]);
        Rectangle::new([(x0, y0), (x1, y1)], weights.colour(p).filled())
    }))?;
    Ok(())
}

/// One cloud of sample points coloured by probability, with the goal marked.
fn cloud_panel(
    area: &Area,
    title: &str,
    labels: (&str, &str),
    box_: [(f64, f64); 2],
    points: &[[f64; 2]],
    weights: &Weights,
    goal: [f64; 2],
) -> DrawResult {
    let mut chart = chart(area, title, labels, box_)?;
    chart.draw_series(weights.order.iter().map(|&j| {
        let c = weights.colour(weights.w[j]);
        Circle::new((points[j][0], points[j][1]), 3, c.filled())
    }))?;
    chart.draw_series(goal_marker((goal[0], goal[1])))?;
    Ok(())
}

/// The goal as a black cross on a white halo (visible on top of the clouds).
fn goal_marker<C: Copy>(at: C) -> [Cross<C, i32>; 2] {
    [
        Cross::new(at, 9, WHITE.stroke_width(6)),
        Cross::new(at, 9, BLACK.stroke_width(2)),
    ]
}

/// A legend strip across the top of a cloud figure (sample colours, goal marker); returns the
/// rest of `area`.
fn with_cloud_legend<'b>(area: &Area<'b>, weights: &Weights) -> DrawResult<Area<'b>> {
    let (strip, rest) = area.split_vertically(34);
    let font = (FONT, 16).into_font();
    let y = 17;
    strip.draw(&Circle::new(
        (80, y),
        4,
        weights.colour(weights.max).filled(),
    ))?;
    strip.draw(&Circle::new((94, y), 4, weights.colour(0.0).filled()))?;
    strip.draw(&Text::new(
        "final state of one sample, coloured by its probability P (scale at the right)",
        (106, y - 7),
        font.clone(),
    ))?;
    for m in goal_marker((700, y)) {
        strip.draw(&m)?;
    }
    strip.draw(&Text::new("goal state", (716, y - 7), font))?;
    Ok(rest)
}

/// Per panel, a box covering the panel's points in `clouds` and its goal.
fn cloud_bounds(clouds: &[&Cloud], panels: &[PanelSpec]) -> Vec<[(f64, f64); 2]> {
    panels
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let pts = clouds
                .iter()
                .flat_map(move |c| c.panels[k].iter())
                .chain([&p.goal]);
            bounds(pts)
        })
        .collect()
}

/// The panels of one cloud in a row of `areas`, titled by `title(panel)`.
fn cloud_row(
    areas: &[Area],
    title: impl Fn(usize, &PanelSpec) -> String,
    cloud: &Cloud,
    boxes: &[[(f64, f64); 2]],
    weights: &Weights,
    panels: &[PanelSpec],
) -> DrawResult {
    for (k, p) in panels.iter().enumerate() {
        let labels = (p.labels[0].as_str(), p.labels[1].as_str());
        cloud_panel(
            &areas[k],
            &title(k, p),
            labels,
            boxes[k],
            &cloud.panels[k],
            weights,
            p.goal,
        )?;
    }
    Ok(())
}

/// Final states under the deterministic control (paper's Fig. 2).
fn fig2(area: &Area, data: &FigureData, weights: &Weights) -> DrawResult {
    let main = with_colour_bar(&with_cloud_legend(area, weights)?, weights)?;
    let np = data.panels.len();
    let areas = main.split_evenly((1, np.max(1)));
    let boxes = cloud_bounds(&[&data.deterministic], &data.panels);
    cloud_row(
        &areas,
        |_, p| format!("Final {} under the deterministic control", p.what),
        &data.deterministic,
        &boxes,
        weights,
        &data.panels,
    )
}

/// Final-state clouds of PP1–PP3 on common axes (paper's Fig. 4).
fn fig4(area: &Area, data: &FigureData, weights: &Weights) -> DrawResult {
    let main = with_colour_bar(&with_cloud_legend(area, weights)?, weights)?;
    let np = data.panels.len().max(1);
    let areas = main.split_evenly((data.clouds.len(), np));
    let all: Vec<&Cloud> = data.clouds.iter().collect();
    let boxes = cloud_bounds(&all, &data.panels);
    for (i, cloud) in data.clouds.iter().enumerate() {
        let row = &areas[i * np..(i + 1) * np];
        cloud_row(
            row,
            |k, p| {
                let letter = char::from(b'a' + ((i * np + k) % 26) as u8);
                format!("({letter}) PP{}: final {}", i + 1, p.what)
            },
            cloud,
            &boxes,
            weights,
            &data.panels,
        )?;
    }
    Ok(())
}

/// The front with the deterministic point and PP1–PP3 (paper's Fig. 3 left).
/// Colours of the classes' fronts in a global front (cycled).
const CLASS_COLOURS: [RGBColor; 4] = [
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
];

/// One class's front in a global front's figure: the class's index, its points and its
/// deterministic point (where its `J2` is known).
type ClassFront = (usize, Vec<(f64, f64)>, Option<(f64, f64)>);

/// The fronts of the classes of a global front (`state.classes`): each class's points, kept
/// in the global front or dominated by another class's, by increasing `J1`.
fn class_fronts(state: &FrontState) -> Vec<ClassFront> {
    state
        .classes
        .iter()
        .enumerate()
        .filter(|(_, c)| c.front.is_some())
        .map(|(i, c)| {
            let mut pts: Vec<(f64, f64)> = state
                .points
                .iter()
                .filter(|p| p.class == Some(i))
                .map(|p| (p.j1, p.j2))
                .chain(
                    state
                        .dominated_by_class
                        .iter()
                        .filter(|d| d.class == i)
                        .map(|d| (d.j1, d.j2)),
                )
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (i, pts, c.j2_at_deterministic.map(|j2| (c.j1, j2)))
        })
        .collect()
}

fn fig3_front(area: &Area, state: &FrontState, marked: &[usize; 3]) -> DrawResult {
    let det = &state.deterministic;
    let mut front: Vec<(f64, f64)> = state.points.iter().map(|p| (p.j1, p.j2)).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    let classes = class_fronts(state);
    let all = || {
        front.iter().copied().chain([(det.j1, det.j2)]).chain(
            classes
                .iter()
                .flat_map(|(_, p, d)| p.iter().copied().chain(*d)),
        )
    };
    let box_ = [
        range(all().map(|p| p.0), 0.08),
        headroom(range(all().map(|p| p.1), 0.08), 0.35),
    ];
    let labels = ("J1: control effort", "J2: mean squared terminal miss");
    let title = match (&state.quality, classes.len()) {
        (Some(q), 0) => format!("Pareto front ({})", q.method),
        (None, 0) => "Pareto front (reference-point method)".to_string(),
        (q, n) => format!(
            "Global Pareto front ({}, {n} classes)",
            q.as_ref()
                .map_or("reference-point".to_string(), |q| q.method.to_string())
        ),
    };
    let mut chart = chart(area, &title, labels, box_)?;
    for (k, (i, pts, class_det)) in classes.iter().enumerate() {
        let c = CLASS_COLOURS[k % CLASS_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(5)))?
            .label(format!("class {} front ({} points)", i + 1, pts.len()))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(5)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
        if let Some(d) = *class_det {
            chart.draw_series(std::iter::once(Cross::new(d, 6, c.stroke_width(2))))?;
        }
    }
    let name = if classes.is_empty() {
        "Pareto front"
    } else {
        "global front"
    };
    chart
        .draw_series(LineSeries::new(
            front.iter().copied(),
            BLACK.stroke_width(2),
        ))?
        .label(format!("{name} ({} points)", front.len()))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart.draw_series(front.iter().map(|&p| Circle::new(p, 3, BLACK.filled())))?;
    chart
        .draw_series(std::iter::once(Cross::new(
            (det.j1, det.j2),
            8,
            DET_COLOUR.stroke_width(3),
        )))?
        .label("deterministic DMOC solution")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, DET_COLOUR.stroke_width(3)));
    for (k, &i) in marked.iter().enumerate() {
        let (p, c) = (&state.points[i], PP_COLOURS[k]);
        let name = format!("PP{}", k + 1);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((p.j1, p.j2))
                    + Circle::new((0, 0), 8, c.stroke_width(3))
                    + Text::new(name.clone(), (10, -22), (FONT, 15).into_font().color(&c)),
            ))?
            .label(format!("{name}: J1 {:.4}, J2 {:.3e}", p.j1, p.j2))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.stroke_width(3)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// Nominal motions of PP1–PP3 (paper's Fig. 3 right): with two curves (the tip's `x` and
/// `y`) one chart, `x` solid and `y` dashed; with more, one panel per curve.
fn fig3_trajectories(area: &Area, data: &FigureData) -> DrawResult {
    let names = &data.trajectory_names;
    let t_final = data.t_final;
    if names.len() > 2 {
        let (title_strip, rest) = area.split_vertically(40);
        title_strip.draw(&Text::new(
            "Nominal motion of PP1 (red), PP2 (green), PP3 (magenta); goal at t_f marked",
            (20, 10),
            (FONT, 18).into_font(),
        ))?;
        let panels = rest.split_evenly((names.len().div_ceil(2), 2));
        for (c, name) in names.iter().enumerate() {
            let values = data
                .motions
                .iter()
                .flat_map(|m| m.values.iter().map(move |v| v[c]))
                .chain(data.trajectory_goals[c]);
            let limits = data.trajectory_limits.get(c).copied().unwrap_or(FREE);
            let y = with_limits(range(values, 0.05), limits);
            let mut chart = chart(
                &panels[c],
                name,
                ("time t (s)", name.as_str()),
                [(0.0, t_final), y],
            )?;
            for (k, m) in data.motions.iter().enumerate() {
                let colour = PP_COLOURS[k % 3].stroke_width(2);
                chart.draw_series(LineSeries::new(
                    m.t.iter().zip(&m.values).map(|(t, v)| (*t, v[c])),
                    colour,
                ))?;
            }
            if let Some(g) = data.trajectory_goals[c] {
                chart.draw_series(goal_marker((t_final, g)))?;
            }
            if limit_lines(&mut chart, limits, y, t_final, "limit")? {
                legend(&mut chart, SeriesLabelPosition::UpperRight)?;
            }
        }
        return Ok(());
    }
    let goals: Vec<f64> = data.trajectory_goals.iter().flatten().copied().collect();
    let values = data
        .motions
        .iter()
        .flat_map(|m| m.values.iter().flatten().copied())
        .chain(goals.iter().copied());
    let limits = |c: usize| data.trajectory_limits.get(c).copied().unwrap_or(FREE);
    let y = (0..names.len()).fold(range(values, 0.05), |y, c| with_limits(y, limits(c)));
    let box_ = [(0.0, t_final), headroom(y, 0.3)];
    let solid = names.first().cloned().unwrap_or_default();
    let dashed = names.get(1).cloned().unwrap_or_default();
    let title = format!("Nominal motion of PP1–PP3 ({solid} solid, {dashed} dashed)");
    let mut chart = chart(
        area,
        &title,
        ("time t (s)", data.trajectory_axis.as_str()),
        box_,
    )?;
    for (k, m) in data.motions.iter().enumerate() {
        let c = PP_COLOURS[k % 3].stroke_width(2);
        if names.len() > 1 {
            chart.draw_series(DashedLineSeries::new(
                m.t.iter().zip(&m.values).map(|(t, x)| (*t, x[1])),
                8,
                5,
                c,
            ))?;
        }
        chart
            .draw_series(LineSeries::new(
                m.t.iter().zip(&m.values).map(|(t, x)| (*t, x[0])),
                c,
            ))?
            .label(format!("PP{}: {solid} (solid), {dashed} (dashed)", k + 1))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new([(0, -3), (20, -3)], c)
                    + PathElement::new([(0, 3), (7, 3)], c)
                    + PathElement::new([(12, 3), (20, 3)], c)
            });
    }
    if !goals.is_empty() {
        let label = names
            .iter()
            .zip(&data.trajectory_goals)
            .filter_map(|(n, g)| g.map(|g| format!("{n} = {g}")))
            .collect::<Vec<_>>()
            .join(", ");
        chart
            .draw_series(
                goals
                    .iter()
                    .map(|&g| goal_marker((t_final, g)))
                    .collect::<Vec<_>>()
                    .into_iter()
                    .flatten(),
            )?
            .label(format!("goal at t_f: {label}"))
            .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    }
    for (c, name) in names.iter().enumerate() {
        limit_lines(
            &mut chart,
            limits(c),
            box_[1],
            t_final,
            &format!("limit of {name}"),
        )?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// The controls of PP1–PP3 over time (steps over the intervals), the deterministic ones grey,
/// one panel per control with its bounds dashed.
fn fig5_controls(area: &Area, data: &FigureData) -> DrawResult {
    let names = &data.control_names;
    let (title_strip, rest) = area.split_vertically(40);
    title_strip.draw(&Text::new(
        "Controls u(t) of PP1 (red), PP2 (green), PP3 (magenta), deterministic (grey); bounds dashed",
        (20, 10),
        (FONT, 18).into_font(),
    ))?;
    let panels = match names.len() {
        0 | 1 => vec![rest],
        n => rest.split_evenly((n.div_ceil(2), 2)),
    };
    let steps = |m: &Series, c: usize| -> Vec<(f64, f64)> {
        m.values
            .iter()
            .enumerate()
            .flat_map(|(k, v)| [(m.t[k], v[c]), (m.t[k + 1], v[c])])
            .collect()
    };
    for (c, name) in names.iter().enumerate() {
        let all = data.controls.iter().chain([&data.deterministic_controls]);
        let values = all.flat_map(|m| m.values.iter().map(move |v| v[c]));
        let bounds = data.control_bounds.get(c).copied().unwrap_or(FREE);
        let y = with_limits(range(values, 0.05), bounds);
        let mut chart = chart(
            &panels[c],
            name,
            ("time t (s)", name.as_str()),
            [(0.0, data.t_final), y],
        )?;
        chart.draw_series(LineSeries::new(
            steps(&data.deterministic_controls, c),
            DET_CONTROL_COLOUR.stroke_width(2),
        ))?;
        for (k, m) in data.controls.iter().enumerate() {
            chart.draw_series(LineSeries::new(
                steps(m, c),
                PP_COLOURS[k % 3].stroke_width(2),
            ))?;
        }
        if limit_lines(&mut chart, bounds, y, data.t_final, "bound")? {
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::moo::{ObjectivePoint, ParetoPoint, ParetoSettings};
    use crate::nlp::Status;
    use crate::solver::SolverKind;

    /// A front through `points` (J1, J2) with the deterministic point `det`.
    fn front(det: (f64, f64), points: &[(f64, f64)]) -> FrontState {
        let mut s = FrontState::new(
            "test",
            SolverKind::Ipopt,
            1,
            ParetoSettings::default(),
            ObjectivePoint {
                j1: det.0,
                j2: det.1,
                controls: Vec::new(),
            },
            0.0,
        )
        .unwrap();
        for (k, &(j1, j2)) in points.iter().enumerate() {
            s.points.push(ParetoPoint {
                j1,
                j2,
                target: [0.0; 2],
                target_normalized: [0.0; 2],
                along: k as i32,
                controls: Vec::new(),
                status: Some(Status::Optimal),
                origin: Default::default(),
                note: None,
                iterations: 0,
                sample_passes: [0; 3],
                pushes: 0,
                time_s: 0.0,
                limit_violation: None,
                class: None,
            });
        }
        s
    }

    fn dominates(p: &ParetoPoint, det: &ObjectivePoint) -> bool {
        p.j1 <= det.j1 && p.j2 <= det.j2
    }

    #[test]
    fn pp1_is_the_closest_dominating_point() {
        // J2 falls with J1; the deterministic point (10, 1) lies above the front. The
        // closest point overall is (10.2, 0.7) (more effort), the closest dominating one
        // (9.5, 0.9).
        let pts = [
            (8.0, 1.5),
            (9.0, 1.05),
            (9.5, 0.9),
            (10.2, 0.7),
            (11.0, 0.5),
            (12.0, 0.35),
            (13.0, 0.3),
        ];
        let s = front((10.0, 1.0), &pts);
        let [pp1, pp2, pp3] = marked_points(&s).unwrap();
        assert_eq!(pp1, 2);
        assert!(dominates(&s.points[pp1], &s.deterministic));
        // every other dominating point is further away (normalized)
        let d = |i: usize| {
            let p = &s.points[i];
            ((p.j1 / 10.0 - 1.0).powi(2) + (p.j2 - 1.0).powi(2)).sqrt()
        };
        for i in 0..pts.len() {
            if dominates(&s.points[i], &s.deterministic) {
                assert!(d(i) >= d(pp1));
            }
        }
        assert_eq!(pp3, 6, "PP3 is the high-effort end");
        assert!(s.points[pp1].j1 < s.points[pp2].j1 && s.points[pp2].j1 < s.points[pp3].j1);
    }

    #[test]
    fn pp2_halves_the_arc_between_pp1_and_pp3() {
        // straight front, unequal spacing: PP1 = (1, 3) dominates (1.05, 3.05); the arc from
        // PP1 to PP3 = (4, 0) has its middle at (2.5, 1.5), nearest point (2.4, 1.6).
        let pts = [
            (0.5, 3.5),
            (1.0, 3.0),
            (1.2, 2.8),
            (2.4, 1.6),
            (3.9, 0.1),
            (4.0, 0.0),
        ];
        let s = front((1.05, 3.05), &pts);
        let m = marked_points(&s).unwrap();
        assert_eq!(m, [1, 3, 5]);
    }

    #[test]
    fn without_a_dominating_point_pp1_is_the_closest() {
        // the deterministic point lies below the (badly approximated) front
        let s = front((10.0, 0.8), &[(9.0, 2.0), (10.5, 0.9), (12.0, 0.6)]);
        let m = marked_points(&s).unwrap();
        assert!(!s.points.iter().any(|p| dominates(p, &s.deterministic)));
        assert_eq!(m, [1, 1, 2], "nothing lies strictly between PP1 and PP3");
    }

    #[test]
    fn single_point_and_empty_fronts() {
        assert_eq!(marked_points(&front((1.0, 1.0), &[])), None);
        assert_eq!(
            marked_points(&front((1.0, 1.0), &[(0.9, 0.9)])),
            Some([0, 0, 0])
        );
    }

    #[test]
    fn tick_labels_follow_the_spacing_and_hide_negative_zero() {
        let f = tick_format((1.495, 1.505));
        assert_eq!(f(&1.5), "1.500");
        assert_eq!(f(&-0.0), "0.000");
        assert_eq!(tick_format((-0.4, 0.6))(&-1e-17), "0.0");
        assert_eq!(tick_format((0.0, 1e-4))(&5e-5), "5.0e-5");
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(7.0), viridis(1.0));
    }
}
