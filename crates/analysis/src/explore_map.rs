//! Pictures of exploration on a task seen from above whose declaration can say where its body is blocked
//! ([`hacesak_envs::TopDown::blocked`]: point-four-rooms): a heat map of the positions visited in training
//! (the state's first two coordinates), with the walls, and the share of free grid cells visited (coverage).

use std::path::Path;
use std::sync::{Arc, Mutex};

use hacesak_runner::config::RunConfig;
use hacesak_runner::files::{FileError, write_atomic};
use hacesak_runner::run::{RunError, Trainer};

/// Grid cells per side over the interior `[−cage, cage]²` (0.2 m each on point-four-rooms's `[−8, 8]²`).
pub const CELLS: usize = 80;
/// Pixels per cell side in the PNG.
const PX: usize = 4;

/// Visit counts on a `CELLS × CELLS` grid over a task's interior (row 0 at the top, y = +cage).
#[derive(Debug, Clone)]
pub struct VisitMap {
    /// Visits per cell, row-major.
    pub counts: Vec<u64>,
    /// Half-width of the interior (m).
    cage: f32,
    /// Whether the task's body at a position is blocked (its declaration's).
    blocked: fn(f32, f32) -> bool,
}

impl PartialEq for VisitMap {
    /// The same counts over the same interior.
    fn eq(&self, other: &Self) -> bool {
        self.counts == other.counts && self.cage == other.cage
    }
}

impl VisitMap {
    /// An empty map of an interior of half-width `cage` in which `blocked` says where the body cannot be.
    pub fn new(cage: f32, blocked: fn(f32, f32) -> bool) -> Self {
        Self { counts: vec![0; CELLS * CELLS], cage, blocked }
    }

    /// An empty map of the task `env`, if its declaration draws it from above with a blocked test.
    pub fn of(env: &str) -> Option<Self> {
        let t = hacesak_envs::find(env)?.top_down?;
        Some(Self::new(t.cage, t.blocked?))
    }

    /// The centre of cell `i` along an axis.
    fn cell_center(&self, i: usize) -> f32 {
        -self.cage + (i as f32 + 0.5) * (2.0 * self.cage / CELLS as f32)
    }

    /// Counts a visit to `(x, y)`.
    pub fn visit(&mut self, x: f32, y: f32) {
        let cage = self.cage;
        let c = |v: f32| (((v + cage) / (2.0 * cage) * CELLS as f32).floor() as isize).clamp(0, CELLS as isize - 1);
        let (col, row) = (c(x) as usize, CELLS - 1 - c(y) as usize);
        self.counts[row * CELLS + col] += 1;
    }

    /// Whether the centre of a cell is free space.
    pub fn free(&self, row: usize, col: usize) -> bool {
        !(self.blocked)(self.cell_center(col), self.cell_center(CELLS - 1 - row))
    }

    /// Share of free cells visited at least once.
    pub fn coverage(&self) -> f64 {
        let (mut free, mut seen) = (0usize, 0usize);
        for r in 0..CELLS {
            for c in 0..CELLS {
                if self.free(r, c) {
                    free += 1;
                    seen += (self.counts[r * CELLS + c] > 0) as usize;
                }
            }
        }
        seen as f64 / free.max(1) as f64
    }

    /// RGB pixels of the map (`CELLS·4` square): walls dark grey, unvisited white, visits from yellow to dark
    /// red on a log scale.
    pub fn pixels(&self) -> Vec<[u8; 3]> {
        let max = self.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
        let side = CELLS * PX;
        let mut px = vec![[255u8; 3]; side * side];
        for r in 0..CELLS {
            for c in 0..CELLS {
                let n = self.counts[r * CELLS + c];
                let color = if self.free(r, c) { visit_colour(n, max) } else { [60, 60, 60] };
                for dy in 0..PX {
                    for dx in 0..PX {
                        px[(r * PX + dy) * side + c * PX + dx] = color;
                    }
                }
            }
        }
        px
    }
}

/// Trains `cfg` (nothing written) while recording visited positions; only for a task [`VisitMap::of`] draws.
pub fn record(cfg: &RunConfig) -> Result<VisitMap, RunError> {
    let Some(empty) = VisitMap::of(&cfg.env.name) else {
        let drawn: Vec<String> =
            hacesak_envs::list().into_iter().map(|(n, _)| n).filter(|n| VisitMap::of(n).is_some()).collect();
        return Err(RunError::Folder(format!(
            "exploration maps are drawn for {}, not `{}`",
            drawn.join(", "),
            cfg.env
        )));
    };
    let map = Arc::new(Mutex::new(empty.clone()));
    let mut t = Trainer::detached(cfg.clone())?;
    let m = map.clone();
    t.set_observer(Box::new(move |s: &[f32]| {
        if let Ok(mut m) = m.lock() {
            m.visit(s[0], s[1]);
        }
    }));
    t.run(false, &mut |_| {})?;
    drop(t);
    Ok(Arc::try_unwrap(map).ok().and_then(|m| m.into_inner().ok()).unwrap_or(empty))
}

/// Writes maps side by side as one PNG, atomically: each panel with axes in m and its label (the variant and
/// its coverage) under it, a colour scale of visits, and `title` above. Without a system font (DejaVu or
/// Liberation Sans) the panels are drawn bare, 8-pixel grey gaps between them.
pub fn write_png(path: &Path, maps: &[(String, VisitMap)], title: &str) -> Result<(), RunError> {
    crate::episode_plot::check_png_output(path)?;
    if crate::report::font_ready() {
        return charts(maps, title)?.png(path);
    }
    let maps: Vec<&VisitMap> = maps.iter().map(|m| &m.1).collect();
    let side = CELLS * PX;
    let gap = 8;
    let w = maps.len() * side + (maps.len().saturating_sub(1)) * gap;
    let mut rgb = vec![200u8; w * side * 3];
    for (k, m) in maps.iter().enumerate() {
        let x0 = k * (side + gap);
        for (i, p) in m.pixels().iter().enumerate() {
            let (y, x) = (i / side, i % side);
            let o = (y * w + x0 + x) * 3;
            rgb[o..o + 3].copy_from_slice(p);
        }
    }
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w as u32, side as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let err = |e: png::EncodingError| RunError::Folder(format!("{}: PNG encoding: {e}", path.display()));
        let (key, text) = hacesak_runner::files::PNG_MARK;
        enc.add_text_chunk(key.into(), text.into()).map_err(err)?;
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(&rgb).map_err(err)?;
    }
    write_atomic(path, &bytes).map_err(|e: FileError| e.into())
}

/// The colour of a free cell with `n` visits, the most visited cell having `max` (log scale).
fn visit_colour(n: u64, max: f64) -> [u8; 3] {
    if n == 0 {
        return [255, 255, 255];
    }
    let t = ((n as f64).ln_1p() / max.ln_1p()).clamp(0.0, 1.0);
    [(255.0 - 115.0 * t) as u8, (230.0 * (1.0 - t)) as u8, (80.0 * (1.0 - t)) as u8]
}

/// The labelled panels of [`write_png`].
fn charts(maps: &[(String, VisitMap)], title: &str) -> Result<crate::episode_plot::Canvas, RunError> {
    use crate::episode_plot::chart_err;
    use plotters::prelude::*;
    let panel = 330usize;
    let scale_w = 110usize;
    let (w, h) = (maps.len() * panel + scale_w, panel + 90);
    let mut buf = vec![255u8; w * h * 3];
    let max = maps.iter().flat_map(|m| m.1.counts.iter().copied()).max().unwrap_or(0).max(1) as f64;
    let cage = maps.first().map_or(1.0, |m| m.1.cage);
    let cell = 2.0 * f64::from(cage) / CELLS as f64;
    let half = f64::from(cage);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(chart_err)?;
        let root = root.titled(title, ("sans-serif", 17)).map_err(chart_err)?;
        let (panels, scale) = root.split_horizontally((maps.len() * panel) as u32);
        for ((label, map), area) in maps.iter().zip(panels.split_evenly((1, maps.len().max(1)))) {
            let mut chart = ChartBuilder::on(&area)
                .margin(6)
                .x_label_area_size(48)
                .y_label_area_size(if std::ptr::eq(map, &maps[0].1) { 40 } else { 8 })
                .build_cartesian_2d(-half..half, -half..half)
                .map_err(chart_err)?;
            let first = std::ptr::eq(map, &maps[0].1);
            let mut mesh = chart.configure_mesh();
            mesh.disable_mesh().x_labels(5).y_labels(5).label_style(("sans-serif", 11)).x_desc(label.as_str());
            mesh.axis_desc_style(("sans-serif", 14));
            if first {
                mesh.y_desc("y (m)");
            } else {
                mesh.disable_y_axis();
            }
            mesh.draw().map_err(chart_err)?;
            let cells = (0..CELLS).flat_map(|r| (0..CELLS).map(move |c| (r, c)));
            chart
                .draw_series(cells.map(|(r, c)| {
                    let x0 = -half + c as f64 * cell;
                    let y1 = half - r as f64 * cell;
                    let col = if map.free(r, c) {
                        let [a, b, d] = visit_colour(map.counts[r * CELLS + c], max);
                        RGBColor(a, b, d)
                    } else {
                        RGBColor(60, 60, 60)
                    };
                    Rectangle::new([(x0, y1 - cell), (x0 + cell, y1)], col.filled())
                }))
                .map_err(chart_err)?;
        }
        // The colour scale: visits per 0.2 m cell, log scale, shared by the panels.
        let mut cb = ChartBuilder::on(&scale)
            .margin_top(10)
            .margin_bottom(48)
            .margin_right(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, (1.0..max.max(2.0)).log_scale())
            .map_err(chart_err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("visits per cell")
            .axis_desc_style(("sans-serif", 13))
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(chart_err)?;
        let steps = 60;
        cb.draw_series((0..steps).map(|i| {
            let (a, b) = (max.powf(i as f64 / steps as f64), max.powf((i + 1) as f64 / steps as f64));
            let [r, g, bl] = visit_colour(a.round() as u64, max);
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
        }))
        .map_err(chart_err)?;
        root.present().map_err(chart_err)?;
    }
    Ok(crate::episode_plot::Canvas::from_rgb(w, h, buf))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_counts_free_cells_and_walls_are_not_free() {
        assert!(VisitMap::of("pendulum").is_none() && VisitMap::of("ant-four-rooms").is_none());
        let mut m = VisitMap::of("point-four-rooms").unwrap();
        assert_eq!(m.coverage(), 0.0);
        assert!(!m.free(CELLS / 2, CELLS / 2), "the centre of the cross is a wall");
        m.visit(5.0, 5.0);
        m.visit(5.01, 5.01);
        let one = m.coverage();
        assert!(one > 0.0 && one < 0.001);
        for i in 0..CELLS {
            for j in 0..CELLS {
                m.visit(m.cell_center(j), m.cell_center(i));
            }
        }
        assert_eq!(m.coverage(), 1.0);
        assert_eq!(m.pixels().len(), (CELLS * PX).pow(2));
    }
}
