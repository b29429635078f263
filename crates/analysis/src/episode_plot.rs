//! `hacesak plot-episode`: one greedy episode of a trained run, drawn as a PNG.
//!
//! - Tasks whose end goal is a position (`ant-four-rooms`, `ant-reacher`, `point-four-rooms`): a top-down view
//!   with the walls (dark), the path of the torso or point (blue, darker as time goes on), the end goal with
//!   its threshold box (gold), and every subgoal as it was set, one colour per level (level 1 red, level 2
//!   green, level 3 purple), each a dot at its `(x, y)` with a thin line to the position it was set from.
//! - Other tasks (`ur5-reacher`, `pendulum`): one panel per end-goal dimension (rows, top to bottom), time
//!   left to right: the achieved value (blue), the end goal and its threshold band (gold), the subgoals set
//!   by each level in that dimension (level colours, a step line). Where the subgoal space is not led by the
//!   end goal's dimensions (the traffic tasks: an AV's speed, the AVs' speed range), the subgoals get panels
//!   of their own below, one per subgoal dimension, each with the state's own value of it (blue).
//!
//! The episode is the first greedy evaluation episode for `seed` (the run's seed by default), so it is one of
//! the episodes the run's own evaluations score.

use std::path::Path;

use hacesak_env::BatchEnv;
use hacesak_hac::coord_spec;
use hacesak_hac::coordinator::IterHac;

use hacesak_runner::files::{FileError, write_atomic};
use hacesak_runner::run::{RunError, STREAM_AGENT_EVAL, STREAM_ENV_EVAL, Trainer};

/// What one greedy episode did, step by step.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace {
    /// Task name.
    pub env: String,
    /// End-goal projection of the state after each primitive step (the environment resets inside the first
    /// step, so the first row is the state after the first action).
    pub achieved: Vec<Vec<f32>>,
    /// The end goal.
    pub goal: Vec<f32>,
    /// End-goal thresholds.
    pub thresholds: Vec<f32>,
    /// For each level below the top, the subgoal it pursued at each step (the goal set by the level above).
    pub subgoals: Vec<Vec<Vec<f32>>>,
    /// Whether subgoal dimension `k` measures what end-goal dimension `k` does (the MuJoCo tasks, the
    /// pendulum), so that subgoals are drawn over the end goal's panels; otherwise (the traffic tasks) they get
    /// panels of their own, beside [`Self::sub_achieved`].
    pub subgoals_on_end_dims: bool,
    /// Subgoal projection of the state after each primitive step (what the subgoals are compared with).
    pub sub_achieved: Vec<Vec<f32>>,
    /// Names of the end-goal and subgoal dimensions with units, where the task gives them
    /// ([`hacesak_env::Task::goal_names`]); the panels are numbered otherwise.
    pub names: (Vec<String>, Vec<String>),
    /// Whether the episode reached its end goal.
    pub success: bool,
    /// The run folder it came from.
    pub run: String,
    /// The episode's seed.
    pub seed: u64,
}

/// Runs one greedy episode of the trained agent in `dir` and records it.
pub fn record(dir: &Path, seed: Option<u64>) -> Result<EpisodeTrace, RunError> {
    let mut t = Trainer::open(dir)?;
    let cfg = t.config().clone();
    let task = t.task().clone();
    let spec = task.spec().clone();
    let seed = seed.unwrap_or(cfg.seed);
    let mut batch = BatchEnv::new(task.clone(), 1, seed, STREAM_ENV_EVAL, 1)?;
    let mut coord = IterHac::new(coord_spec(&cfg.hac, &spec, false), &batch, seed, STREAM_AGENT_EVAL);
    let levels = cfg.levels;
    let mut trace = EpisodeTrace {
        env: cfg.env.name.clone(),
        achieved: Vec::new(),
        goal: Vec::new(),
        thresholds: spec.end_goal_thresholds.clone(),
        subgoals: vec![Vec::new(); levels.saturating_sub(1)],
        subgoals_on_end_dims: hacesak_envs::find(&cfg.env.name).is_none_or(|d| d.subgoals_on_end_dims),
        sub_achieved: Vec::new(),
        names: task.goal_names(),
        success: false,
        run: dir.display().to_string(),
        seed,
    };
    let mut proj = vec![0.0; spec.end_goal_dim];
    let mut sub = vec![0.0; spec.subgoal_dim];
    let mut done = Vec::new();
    while done.is_empty() {
        coord.step(&mut batch, t.agent_mut(), &mut done);
        if trace.achieved.is_empty() {
            trace.goal = batch.goal(0).to_vec();
        }
        task.project_end(batch.state(0), &mut proj);
        trace.achieved.push(proj.clone());
        if levels > 1 {
            task.project_sub(batch.state(0), &mut sub);
            trace.sub_achieved.push(sub.clone());
        }
        for (l, s) in trace.subgoals.iter_mut().enumerate() {
            s.push(coord.goal(l, 0).to_vec());
        }
    }
    trace.success = done[0].success_hac;
    Ok(trace)
}

/// A plain RGB raster.
pub(crate) struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    pub(crate) fn new(w: usize, h: usize) -> Self {
        Self { w, h, rgb: vec![255; w * h * 3] }
    }

    pub(crate) fn put(&mut self, x: isize, y: isize, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let o = (y as usize * self.w + x as usize) * 3;
            self.rgb[o..o + 3].copy_from_slice(&c);
        }
    }

    pub(crate) fn rect(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, c: [u8; 3]) {
        let (xa, xb) = (x0.min(x1).round() as isize, x0.max(x1).round() as isize);
        let (ya, yb) = (y0.min(y1).round() as isize, y0.max(y1).round() as isize);
        for y in ya..=yb {
            for x in xa..=xb {
                self.put(x, y, c);
            }
        }
    }

    fn outline(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, c: [u8; 3]) {
        self.line(x0, y0, x1, y0, c, 0);
        self.line(x1, y0, x1, y1, c, 0);
        self.line(x1, y1, x0, y1, c, 0);
        self.line(x0, y1, x0, y0, c, 0);
    }

    fn disc(&mut self, x: f32, y: f32, r: f32, c: [u8; 3]) {
        let ri = r.ceil() as isize;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if (dx * dx + dy * dy) as f32 <= r * r {
                    self.put(x.round() as isize + dx, y.round() as isize + dy, c);
                }
            }
        }
    }

    fn line(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, c: [u8; 3], thick: isize) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f32 / n as f32;
            let (x, y) = ((x0 + t * (x1 - x0)).round() as isize, (y0 + t * (y1 - y0)).round() as isize);
            for d in -thick..=thick {
                self.put(x + d, y, c);
                self.put(x, y + d, c);
            }
        }
    }

    /// A canvas holding `rgb` (`w × h` pixels, 3 bytes each), e.g. what a plotters bitmap drew.
    pub(crate) fn from_rgb(w: usize, h: usize, rgb: Vec<u8>) -> Self {
        debug_assert_eq!(rgb.len(), w * h * 3);
        Self { w, h, rgb }
    }

    pub(crate) fn png(&self, path: &Path) -> Result<(), RunError> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let err = |e: png::EncodingError| RunError::Folder(format!("{}: PNG encoding: {e}", path.display()));
            let (key, text) = hacesak_runner::files::PNG_MARK;
            enc.add_text_chunk(key.into(), text.into()).map_err(err)?;
            let mut writer = enc.write_header().map_err(err)?;
            writer.write_image_data(&self.rgb).map_err(err)?;
        }
        write_atomic(path, &bytes).map_err(|e: FileError| e.into())
    }
}

const LEVEL_COLOURS: [[u8; 3]; 3] = [[220, 40, 40], [30, 150, 60], [140, 60, 190]];
const GOLD: [u8; 3] = [230, 170, 0];
const WALL: [u8; 3] = [70, 60, 55];

/// Axis-aligned boxes `(x0, x1, y0, y1)`.
type Boxes = Vec<(f32, f32, f32, f32)>;

/// The arena of a task seen from above (its declaration's [`hacesak_envs::TopDown`]): half-width of the
/// interior and inner wall boxes.
fn arena(env: &str) -> Option<(f32, Boxes)> {
    hacesak_envs::find(env).and_then(|d| d.top_down).map(|t| (t.cage, t.walls.to_vec()))
}

/// Draws `trace` into a PNG at `path`: with axes in the task's units, a legend and a title naming the task, the
/// run, the seed and the outcome; without a system font (DejaVu or Liberation Sans), the same picture bare.
pub fn write_png(trace: &EpisodeTrace, path: &Path) -> Result<(), RunError> {
    check_png_output(path)?;
    let font = crate::report::font_ready();
    match arena(&trace.env) {
        Some((cage, walls)) if font => top_down_chart(trace, cage, &walls)?.png(path),
        Some((cage, walls)) => top_down(trace, cage, &walls).png(path),
        None if font => traces_chart(trace)?.png(path),
        None => traces(trace).png(path),
    }
}

/// Refuses a picture's output path where something other than a picture of hacesak's is
/// ([`hacesak_runner::files::check_output_file`]).
pub(crate) fn check_png_output(path: &Path) -> Result<(), RunError> {
    hacesak_runner::files::check_output_file(path, &hacesak_runner::files::is_our_png)
        .map_err(|e| RunError::Folder(e.to_string()))
}

fn title(trace: &EpisodeTrace) -> String {
    let outcome = if trace.success { "end goal reached" } else { "end goal not reached" };
    let run = Path::new(&trace.run).file_name().map_or(trace.run.clone(), |n| n.to_string_lossy().into_owned());
    format!("{}: a greedy episode of {run}, seed {}, {} steps, {outcome}", trace.env, trace.seed, trace.achieved.len())
}

/// A plotters drawing error of the labelled pictures (episode plots, exploration maps, time-space diagrams).
pub(crate) fn chart_err<E: std::error::Error + Send + Sync>(e: plotters::drawing::DrawingAreaErrorKind<E>) -> RunError {
    RunError::Folder(format!("drawing a picture: {e}"))
}

fn rgb(c: [u8; 3]) -> plotters::style::RGBColor {
    plotters::style::RGBColor(c[0], c[1], c[2])
}

/// The colour of the path at fraction `t` of the episode (light to dark blue).
fn path_colour(t: f32) -> [u8; 3] {
    [(120.0 * (1.0 - t)) as u8 + 20, (160.0 * (1.0 - t)) as u8 + 60, 230]
}

/// The top-down chart of [`top_down_chart`]: metres on both axes.
type TopDownChart<'a, 'b> = plotters::chart::ChartContext<
    'a,
    plotters::backend::BitMapBackend<'b>,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The cage of half-width `cage` (m) around the picture and the `walls` inside it, then the end goal with its
/// thresholds, with their legend entries.
fn draw_walls_and_goal(
    chart: &mut TopDownChart<'_, '_>,
    trace: &EpisodeTrace,
    cage: f32,
    walls: &[(f32, f32, f32, f32)],
) -> Result<(), RunError> {
    use plotters::prelude::*;
    let half = f64::from(cage) + 0.5;
    let c = f64::from(cage);
    let wall = rgb(WALL).filled();
    let mut boxes =
        vec![(-half, -c, -half, half), (c, half, -half, half), (-half, half, -half, -c), (-half, half, c, half)];
    boxes.extend(walls.iter().map(|&(x0, x1, y0, y1)| (f64::from(x0), f64::from(x1), f64::from(y0), f64::from(y1))));
    chart
        .draw_series(boxes.iter().map(|&(x0, x1, y0, y1)| Rectangle::new([(x0, y0), (x1, y1)], wall)))
        .map_err(chart_err)?
        .label("walls")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], wall));
    let f = |v: f32| f64::from(v);
    let (gx, gy, tx, ty) = (f(trace.goal[0]), f(trace.goal[1]), f(trace.thresholds[0]), f(trace.thresholds[1]));
    chart
        .draw_series([
            Rectangle::new([(gx - tx, gy - ty), (gx + tx, gy + ty)], RGBColor(255, 236, 170).filled()),
            Rectangle::new([(gx - tx, gy - ty), (gx + tx, gy + ty)], rgb(GOLD).stroke_width(2)),
        ])
        .map_err(chart_err)?;
    chart
        .draw_series(std::iter::once(Circle::new((gx, gy), 6, rgb(GOLD).filled())))
        .map_err(chart_err)?
        .label("end goal and its thresholds")
        .legend(|(x, y)| Circle::new((x + 7, y), 5, rgb(GOLD).filled()));
    Ok(())
}

/// The path, light to dark as time goes on, and each level's subgoals (in grey, from where they were set),
/// with their legend entries.
fn draw_path_and_subgoals(chart: &mut TopDownChart<'_, '_>, trace: &EpisodeTrace) -> Result<(), RunError> {
    use plotters::prelude::*;
    let f = |v: f32| f64::from(v);
    let n = trace.achieved.len().max(2);
    for (i, seg) in trace.achieved.windows(2).enumerate() {
        let col = rgb(path_colour(i as f32 / (n - 1) as f32));
        let pts = [(f(seg[0][0]), f(seg[0][1])), (f(seg[1][0]), f(seg[1][1]))];
        let s = chart.draw_series(LineSeries::new(pts, col.stroke_width(2))).map_err(chart_err)?;
        if i == 0 {
            s.label("path (light to dark as time goes on)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], rgb(path_colour(0.5)).stroke_width(2)));
        }
    }
    for (l, goals) in trace.subgoals.iter().enumerate() {
        let col = rgb(LEVEL_COLOURS[l % LEVEL_COLOURS.len()]);
        let mut set = Vec::new();
        for (i, g) in goals.iter().enumerate() {
            if i == 0 || goals[i - 1] != *g {
                let from = &trace.achieved[i.saturating_sub(1)];
                set.push(((f(from[0]), f(from[1])), (f(g[0]), f(g[1]))));
            }
        }
        for (a, b) in &set {
            chart.draw_series(LineSeries::new([*a, *b], RGBColor(200, 200, 200))).map_err(chart_err)?;
        }
        chart
            .draw_series(set.iter().map(|(_, b)| Circle::new(*b, 4, col.filled())))
            .map_err(chart_err)?
            .label(format!("subgoals of level {} (grey: from where they were set)", l + 1))
            .legend(move |(x, y)| Circle::new((x + 7, y), 4, col.filled()));
    }
    Ok(())
}

/// [`top_down`] with axes (m), a legend and a title.
fn top_down_chart(trace: &EpisodeTrace, cage: f32, walls: &[(f32, f32, f32, f32)]) -> Result<Canvas, RunError> {
    use plotters::prelude::*;
    let (w, h) = (760usize, 800usize);
    let mut buf = vec![255u8; w * h * 3];
    let half = f64::from(cage) + 0.5;
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(chart_err)?;
        let root = root.titled(&title(trace), ("sans-serif", 17)).map_err(chart_err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-half..half, -half..half)
            .map_err(chart_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .axis_desc_style(("sans-serif", 15))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(chart_err)?;
        draw_walls_and_goal(&mut chart, trace, cage, walls)?;
        draw_path_and_subgoals(&mut chart, trace)?;
        let f = |v: f32| f64::from(v);
        if let Some(start) = trace.achieved.first() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (f(start[0]), f(start[1])),
                    6,
                    RGBColor(20, 60, 230).filled(),
                )))
                .map_err(chart_err)?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 7, y), 5, RGBColor(20, 60, 230).filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(chart_err)?;
        root.present().map_err(chart_err)?;
    }
    Ok(Canvas::from_rgb(w, h, buf))
}

/// One row of a traces picture: a value over the episode, the band it should end in (the end goal ± its
/// threshold; none for a subgoal dimension) and, per level below the top, the subgoal in this dimension.
struct Panel {
    label: String,
    achieved: Vec<f32>,
    band: Option<(f32, f32)>,
    subgoals: Vec<Vec<f32>>,
}

impl Panel {
    /// The lowest and highest value the panel draws.
    fn range(&self) -> (f32, f32) {
        let band = self.band.map(|(g, t)| [g - t, g + t]);
        let vals = self.achieved.iter().chain(band.iter().flatten()).chain(self.subgoals.iter().flatten());
        vals.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
    }
}

/// The rows of a traces picture: one per end-goal dimension, then, where subgoals are not drawn over them,
/// one per subgoal dimension.
fn panels(trace: &EpisodeTrace) -> Vec<Panel> {
    let column = |rows: &[Vec<f32>], k: usize| rows.iter().filter_map(|r| r.get(k).copied()).collect::<Vec<_>>();
    let subgoals = |k: usize| trace.subgoals.iter().map(|g| column(g, k)).collect::<Vec<_>>();
    let mut out: Vec<Panel> = (0..trace.goal.len())
        .map(|k| Panel {
            label: trace.names.0.get(k).cloned().unwrap_or_else(|| format!("end-goal dimension {k}")),
            achieved: column(&trace.achieved, k),
            band: Some((trace.goal[k], trace.thresholds[k])),
            subgoals: if trace.subgoals_on_end_dims { subgoals(k) } else { Vec::new() },
        })
        .collect();
    if !trace.subgoals_on_end_dims {
        let dims = trace.sub_achieved.first().map_or(0, Vec::len);
        out.extend((0..dims).map(|k| Panel {
            label: trace.names.1.get(k).map_or_else(|| format!("subgoal dimension {k}"), |n| format!("subgoal: {n}")),
            achieved: column(&trace.sub_achieved, k),
            band: None,
            subgoals: subgoals(k),
        }));
    }
    out
}

/// [`traces`] with axes (steps, the dimension's value), a legend and a title.
fn traces_chart(trace: &EpisodeTrace) -> Result<Canvas, RunError> {
    use plotters::prelude::*;
    let rows = panels(trace);
    let d = rows.len();
    let (w, ph) = (960usize, 220usize);
    let h = d * ph + 40;
    let mut buf = vec![255u8; w * h * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(chart_err)?;
        let root = root.titled(&title(trace), ("sans-serif", 17)).map_err(chart_err)?;
        let areas = root.split_evenly((d, 1));
        let steps = trace.achieved.len().max(2);
        let end = (steps - 1) as f64;
        for (k, (panel, row)) in areas.iter().zip(&rows).enumerate() {
            let (lo, hi) = row.range();
            let (lo, hi) = (f64::from(lo), f64::from(hi));
            let pad = ((hi - lo) * 0.05).max(1e-3);
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(if k + 1 == d { 36 } else { 20 })
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..end, (lo - pad)..(hi + pad))
                .map_err(chart_err)?;
            let xdesc = if k + 1 == d { "primitive steps" } else { "" };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(xdesc)
                .y_desc(row.label.as_str())
                .axis_desc_style(("sans-serif", 14))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(chart_err)?;
            if let Some((g, t)) = row.band {
                let (g, t) = (f64::from(g), f64::from(t));
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(0.0, g - t), (end, g + t)],
                        RGBColor(255, 236, 170).filled(),
                    )))
                    .map_err(chart_err)?
                    .label("end goal ± threshold")
                    .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], RGBColor(255, 236, 170).filled()));
                chart.draw_series(LineSeries::new([(0.0, g), (end, g)], rgb(GOLD))).map_err(chart_err)?;
            }
            for (l, goals) in row.subgoals.iter().enumerate() {
                let col = rgb(LEVEL_COLOURS[l % LEVEL_COLOURS.len()]);
                let pts: Vec<(f64, f64)> = goals
                    .iter()
                    .enumerate()
                    .flat_map(|(i, &g)| [(i as f64, f64::from(g)), ((i + 1) as f64, f64::from(g))])
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, col))
                    .map_err(chart_err)?
                    .label(format!("subgoal of level {}", l + 1))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], col));
            }
            let blue = RGBColor(20, 60, 230);
            // Segment by segment: a thick polyline's mitred joints spike far past a sharp reversal (an AV
            // leaving the control range makes the speed range jump).
            let pts: Vec<(f64, f64)> =
                row.achieved.iter().enumerate().map(|(i, &a)| (i as f64, f64::from(a))).collect();
            chart
                .draw_series(pts.windows(2).map(|w| PathElement::new(vec![w[0], w[1]], blue.stroke_width(2))))
                .map_err(chart_err)?
                .label("achieved")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], blue.stroke_width(2)));
            // A legend on the first panel, and on the first subgoal panel (its series differ).
            if k == 0 || (row.band.is_none() && rows[k - 1].band.is_some()) {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.3))
                    .label_font(("sans-serif", 12))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(chart_err)?;
            }
        }
        root.present().map_err(chart_err)?;
    }
    Ok(Canvas::from_rgb(w, h, buf))
}

fn top_down(trace: &EpisodeTrace, cage: f32, walls: &[(f32, f32, f32, f32)]) -> Canvas {
    let side = 640usize;
    let half = cage + 0.5;
    let scale = side as f32 / (2.0 * half);
    let px = |x: f32| (x + half) * scale;
    let py = |y: f32| (half - y) * scale;
    let mut c = Canvas::new(side, side);
    // Outer walls (the 0.5 border) and inner walls.
    c.rect(0.0, 0.0, side as f32, px(-cage), WALL);
    c.rect(px(cage), 0.0, side as f32, side as f32, WALL);
    c.rect(0.0, 0.0, side as f32, py(cage), WALL);
    c.rect(0.0, py(-cage), side as f32, side as f32, WALL);
    for &(x0, x1, y0, y1) in walls {
        c.rect(px(x0), py(y1), px(x1), py(y0), WALL);
    }
    // End goal and its threshold box.
    let (gx, gy) = (trace.goal[0], trace.goal[1]);
    let (tx, ty) = (trace.thresholds[0], trace.thresholds[1]);
    c.rect(px(gx - tx), py(gy + ty), px(gx + tx), py(gy - ty), [255, 236, 170]);
    c.outline(px(gx - tx), py(gy + ty), px(gx + tx), py(gy - ty), GOLD);
    c.disc(px(gx), py(gy), 5.0, GOLD);
    // Path, lighter to darker blue.
    let n = trace.achieved.len().max(2);
    for (i, w) in trace.achieved.windows(2).enumerate() {
        let t = i as f32 / (n - 1) as f32;
        let col = path_colour(t);
        c.line(px(w[0][0]), py(w[0][1]), px(w[1][0]), py(w[1][1]), col, 1);
    }
    // Subgoals, each where it was first set, with a line from the position it was set from.
    for (l, goals) in trace.subgoals.iter().enumerate() {
        let col = LEVEL_COLOURS[l % LEVEL_COLOURS.len()];
        for (i, g) in goals.iter().enumerate() {
            if i == 0 || goals[i - 1] != *g {
                let from = &trace.achieved[i.saturating_sub(1)];
                c.line(px(from[0]), py(from[1]), px(g[0]), py(g[1]), [200, 200, 200], 0);
                c.disc(px(g[0]), py(g[1]), 3.5, col);
            }
        }
    }
    if let Some(start) = trace.achieved.first() {
        c.disc(px(start[0]), py(start[1]), 5.0, [20, 60, 230]);
    }
    c
}

fn traces(trace: &EpisodeTrace) -> Canvas {
    let rows = panels(trace);
    let d = rows.len();
    let (w, ph, gap) = (900usize, 180usize, 12usize);
    let mut c = Canvas::new(w, d * ph + (d.saturating_sub(1)) * gap);
    let steps = trace.achieved.len().max(2);
    let sx = |i: usize| 10.0 + (w as f32 - 20.0) * i as f32 / (steps - 1) as f32;
    for (k, row) in rows.iter().enumerate() {
        let top = (k * (ph + gap)) as f32;
        let (lo, hi) = row.range();
        let span = (hi - lo).max(1e-3);
        let sy = |v: f32| top + 8.0 + (ph as f32 - 16.0) * (1.0 - (v - lo) / span);
        c.outline(0.0, top, w as f32 - 1.0, top + ph as f32 - 1.0, [180, 180, 180]);
        if let Some((g, t)) = row.band {
            c.rect(sx(0), sy(g + t), sx(steps - 1), sy(g - t), [255, 236, 170]);
            c.line(sx(0), sy(g), sx(steps - 1), sy(g), GOLD, 0);
        }
        for (l, goals) in row.subgoals.iter().enumerate() {
            let col = LEVEL_COLOURS[l % LEVEL_COLOURS.len()];
            for (i, w2) in goals.windows(2).enumerate() {
                c.line(sx(i), sy(w2[0]), sx(i + 1), sy(w2[0]), col, 0);
                c.line(sx(i + 1), sy(w2[0]), sx(i + 1), sy(w2[1]), col, 0);
            }
        }
        for (i, w2) in row.achieved.windows(2).enumerate() {
            c.line(sx(i), sy(w2[0]), sx(i + 1), sy(w2[1]), [20, 60, 230], 1);
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3-step trace of 2 levels: end goal of 2 dimensions, subgoals of `sub` dimensions.
    fn trace(on_end_dims: bool, sub: usize) -> EpisodeTrace {
        let row = |base: f32, n: usize| (0..n).map(|k| base + k as f32).collect::<Vec<f32>>();
        EpisodeTrace {
            env: if on_end_dims { "pendulum" } else { "highway" }.into(),
            achieved: (0..3).map(|i| row(i as f32, 2)).collect(),
            goal: vec![8.0, 0.0],
            thresholds: vec![1.0, 2.5],
            subgoals: vec![(0..3).map(|i| row(10.0 + i as f32, sub)).collect()],
            subgoals_on_end_dims: on_end_dims,
            sub_achieved: (0..3).map(|i| row(20.0 + i as f32, sub)).collect(),
            names: (Vec::new(), Vec::new()),
            success: false,
            run: "r".into(),
            seed: 0,
        }
    }

    #[test]
    fn subgoals_of_another_space_get_panels_of_their_own() {
        // The pendulum: subgoal dimension k is end-goal dimension k, drawn over it.
        let p = panels(&trace(true, 2));
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].subgoals, vec![vec![11.0, 12.0, 13.0]]);
        assert_eq!(p[1].band, Some((0.0, 2.5)));
        // The highway's speed range: nothing over the (mean, std) panels, two subgoal panels with the state's
        // own range beside the subgoals.
        let p = panels(&trace(false, 2));
        assert_eq!(
            p.iter().map(|p| p.label.as_str()).collect::<Vec<_>>(),
            ["end-goal dimension 0", "end-goal dimension 1", "subgoal dimension 0", "subgoal dimension 1"]
        );
        assert!(p[..2].iter().all(|p| p.subgoals.is_empty() && p.band.is_some()));
        assert_eq!((p[3].achieved.clone(), p[3].band), (vec![21.0, 22.0, 23.0], None));
        assert_eq!(p[3].subgoals, vec![vec![11.0, 12.0, 13.0]]);
        assert_eq!(p[3].range(), (11.0, 23.0));
        // Names where the task gives them.
        let mut t = trace(false, 2);
        t.names = (vec!["mean speed (m/s)".into(), "spread (m/s)".into()], vec!["lowest AV speed (m/s)".into()]);
        let labels: Vec<String> = panels(&t).into_iter().map(|p| p.label).collect();
        assert_eq!(
            labels,
            ["mean speed (m/s)", "spread (m/s)", "subgoal: lowest AV speed (m/s)", "subgoal dimension 1"]
        );
        // Five slot speeds: five subgoal panels; both pictures draw.
        let t = trace(false, 5);
        assert_eq!(panels(&t).len(), 7);
        let plain = traces(&t);
        assert_eq!((plain.w, plain.h), (900, 7 * 180 + 6 * 12));
    }
}
