//! Figures of the paper's evaluation (§IV), drawn with plotters, each written
//! as PNG and SVG: grouped bar charts of mean ± std over seeds (Figs. 3–4),
//! 3D paths of four UAVs over the map (Fig. 5) and their altitude over time,
//! and one series-day of forecasts (Fig. 2).
//!
//! [`plot_mission`] is `fortune plot mission RECORD --scenario FILE -o DIR`:
//! the 3D paths and altitude figures of a mission record written by
//! `fortune mission -o`.

use crate::UserError;
use crate::inputs::{self, InputError};
use crate::report::PlotReport;
use fortune_fleet::mission::MissionRecord;
use fortune_model::Scenario;
use fortune_model::plan::{Plan, SegmentKind};
use fortune_model::scenario::PoiKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT: &str = "sans-serif";

/// A figure that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// No usable font: the environment or `FORTUNE_FONT` is wrong.
    #[error("{0}")]
    Font(String),
    #[error("creating {}: {error}", path.display())]
    CreateDir {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("drawing {}: {error}", path.display())]
    Draw { path: PathBuf, error: DrawError },
    #[error("writing {}: {error}", path.display())]
    Write { path: PathBuf, error: DrawError },
}

impl UserError for FigureError {
    fn is_bad_input(&self) -> bool {
        matches!(self, Self::Font(_))
    }
}

/// What a plotters backend reports, type-erased (each backend has its own
/// error type).
pub type DrawError = Box<dyn std::error::Error + Send + Sync>;
type DrawResult = Result<(), DrawError>;

/// Fonts tried in order (the first existing file is used).
fn font_candidates() -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Some(p) = std::env::var_os("FORTUNE_FONT").filter(|p| !p.is_empty()) {
        v.push(PathBuf::from(p));
    }
    v.push("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf".into());
    v.push("/usr/share/fonts/TTF/DejaVuSans.ttf".into());
    v
}

/// Register a TTF font as plotters' "sans-serif" (once per process).
pub fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let r = REGISTERED.get_or_init(|| {
        let candidates = font_candidates();
        let Some(path) = candidates.iter().find(|p| p.is_file()) else {
            let list: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
            return Err(format!(
                "no font found for the figures (looked at $FORTUNE_FONT and {}); install one with \
                 `apt-get install fonts-dejavu-core` or set FORTUNE_FONT to a .ttf file",
                list.join(", ")
            ));
        };
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read font {}: {e}", path.display()))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .map_err(|_| format!("{} is not a usable TrueType/OpenType font", path.display()))?;
        Ok(path.clone())
    });
    r.as_ref()
        .map(|_| ())
        .map_err(|e| FigureError::Font(e.clone()))
}

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Draw `fig` into DIR/STEM.png and DIR/STEM.svg.
fn render<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, FigureError> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|error| FigureError::CreateDir {
        path: dir.to_path_buf(),
        error,
    })?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    {
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| drawing(&png, e))?;
        root.present().map_err(|e| writing(&png, e))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| drawing(&svg, e))?;
        root.present().map_err(|e| writing(&svg, e))?;
    }
    Ok(vec![png, svg])
}

fn drawing(path: &Path, error: DrawError) -> FigureError {
    FigureError::Draw {
        path: path.to_path_buf(),
        error,
    }
}

fn writing<E>(path: &Path, e: DrawingAreaErrorKind<E>) -> FigureError
where
    E: std::error::Error + Send + Sync + 'static,
{
    FigureError::Write {
        path: path.to_path_buf(),
        error: Box::new(e),
    }
}

fn rgb(hex: u32) -> RGBColor {
    RGBColor((hex >> 16) as u8, (hex >> 8) as u8, hex as u8)
}

/// Series colours of the bar charts (first = the paper's method).
const SERIES_COLOURS: [u32; 8] = [
    0xd62728, 0x1f77b4, 0x2ca02c, 0xff7f0e, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f,
];
/// Trajectory colours (kept apart from the PoI colours blue/orange/red).
const PATH_COLOURS: [u32; 6] = [0x2ca02c, 0x9467bd, 0x000000, 0x17becf, 0x8c564b, 0xe377c2];
const TYPE_I: u32 = 0x1f77b4;
const TYPE_II: u32 = 0xff7f0e;
const TYPE_III: u32 = 0xd62728;

enum Mark {
    Box(RGBColor),
    Line(RGBColor, u32),
    Dot(RGBColor),
    Triangle(RGBColor),
    Cross(RGBColor),
    Building,
}

/// A legend panel drawn in its own area (never overlaps the data).
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    heading: &str,
    entries: &[(String, Mark)],
    top: i32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let text = (FONT, 15).into_font().color(&BLACK);
    area.draw(&Text::new(
        heading.to_string(),
        (8, top),
        (FONT, 16).into_font().color(&BLACK),
    ))?;
    for (i, (label, mark)) in entries.iter().enumerate() {
        let y = top + 30 + 26 * i as i32;
        let (x0, cy) = (10, y + 7);
        match mark {
            Mark::Box(c) => {
                area.draw(&Rectangle::new([(x0, y), (x0 + 22, y + 14)], c.filled()))?;
            }
            Mark::Line(c, w) => {
                area.draw(&PathElement::new(
                    vec![(x0, cy), (x0 + 22, cy)],
                    c.stroke_width(*w),
                ))?;
            }
            Mark::Dot(c) => {
                area.draw(&Circle::new((x0 + 11, cy), 5, c.filled()))?;
            }
            Mark::Triangle(c) => {
                area.draw(&TriangleMarker::new((x0 + 11, cy), 7, c.filled()))?;
            }
            Mark::Cross(c) => {
                area.draw(&Cross::new((x0 + 11, cy), 5, c.stroke_width(2)))?;
            }
            Mark::Building => {
                area.draw(&Rectangle::new(
                    [(x0, y), (x0 + 22, y + 14)],
                    rgb(0x999999).mix(0.25).filled(),
                ))?;
                area.draw(&Rectangle::new(
                    [(x0, y), (x0 + 22, y + 14)],
                    rgb(0x666666).stroke_width(1),
                ))?;
            }
        }
        area.draw(&Text::new(label.clone(), (x0 + 32, y), text.clone()))?;
    }
    Ok(())
}

// ---------------------------------------------------------------- bar charts

/// A grouped bar chart: one group per preset, one bar per method, error bars
/// of one standard deviation.
#[derive(Clone, Debug)]
pub struct BarChart {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub groups: Vec<String>,
    /// Legend names of the series (methods).
    pub series: Vec<String>,
    /// mean[series][group] (NaN: no value, no bar).
    pub mean: Vec<Vec<f64>>,
    pub std: Vec<Vec<f64>>,
    /// Values are rates in [0, 1] (axis 0..1, error bars clipped to it).
    pub rate: bool,
    pub legend_heading: String,
    /// A line of small print under the title.
    pub note: String,
}

impl BarChart {
    fn y_range(&self) -> (f64, f64) {
        if self.rate {
            return (0.0, 1.05);
        }
        let mut lo: f64 = 0.0;
        let mut hi: f64 = 0.0;
        for (ms, ss) in self.mean.iter().zip(&self.std) {
            for (&m, &s) in ms.iter().zip(ss) {
                if m.is_finite() {
                    let s = if s.is_finite() { s } else { 0.0 };
                    lo = lo.min(m - s);
                    hi = hi.max(m + s);
                }
            }
        }
        if hi <= lo {
            hi = lo + 1.0;
        }
        let pad = 0.08 * (hi - lo);
        (if lo < 0.0 { lo - pad } else { 0.0 }, hi + pad)
    }
}

impl Figure for BarChart {
    fn size(&self) -> (u32, u32) {
        (1100, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(860);
        let titled = main.titled(&self.title, (FONT, 22).into_font().color(&BLACK))?;
        let (note_area, plot_area) = titled.split_vertically(24);
        note_area.draw(&Text::new(
            self.note.clone(),
            (80, 2),
            (FONT, 14).into_font().color(&rgb(0x444444)),
        ))?;
        let n = self.groups.len().max(1);
        let (ylo, yhi) = self.y_range();
        let mut chart = ChartBuilder::on(&plot_area)
            .margin_left(10)
            .margin_right(20)
            .margin_top(10)
            .margin_bottom(5)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, ylo..yhi)?;
        let rate = self.rate;
        let fmt_y = move |v: &f64| {
            if rate || (yhi - ylo) < 10.0 {
                format!("{v:.1}")
            } else {
                format!("{v:.0}")
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_labels(if rate { 11 } else { 10 })
            .y_max_light_lines(1)
            .y_label_formatter(&fmt_y)
            .x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xeeeeee))
            .bold_line_style(rgb(0xdddddd))
            .draw()?;
        // Group names under the x axis, centred on their groups.
        let group_font = (FONT, 17)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top));
        for (g, name) in self.groups.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(g as f64, ylo));
            root.draw(&Text::new(name.clone(), (px, py + 8), group_font.clone()))?;
        }
        let k = self.series.len().max(1);
        let group_w = 0.8;
        let bar_w = group_w / k as f64;
        for (s, name) in self.series.iter().enumerate() {
            let colour = rgb(SERIES_COLOURS[s % SERIES_COLOURS.len()]);
            let mut bars = Vec::new();
            let mut errs = Vec::new();
            for g in 0..self.groups.len() {
                let m = self
                    .mean
                    .get(s)
                    .and_then(|v| v.get(g))
                    .copied()
                    .unwrap_or(f64::NAN);
                if !m.is_finite() {
                    continue;
                }
                let sd = self
                    .std
                    .get(s)
                    .and_then(|v| v.get(g))
                    .copied()
                    .filter(|x| x.is_finite())
                    .unwrap_or(0.0);
                let x0 = g as f64 - group_w / 2.0 + s as f64 * bar_w;
                let x1 = x0 + bar_w;
                let gap = bar_w * 0.08;
                bars.push(Rectangle::new(
                    [(x0 + gap, 0.0f64.max(ylo)), (x1 - gap, m)],
                    colour.filled(),
                ));
                let (mut lo, mut hi) = (m - sd, m + sd);
                if rate {
                    lo = lo.max(0.0);
                    hi = hi.min(1.0);
                }
                if sd > 0.0 {
                    // Error bar: a vertical line with caps (no mean marker).
                    let (cx, cap) = ((x0 + x1) / 2.0, bar_w * 0.22);
                    errs.push(PathElement::new(
                        vec![(cx, lo), (cx, hi)],
                        BLACK.stroke_width(1),
                    ));
                    errs.push(PathElement::new(
                        vec![(cx - cap, lo), (cx + cap, lo)],
                        BLACK.stroke_width(1),
                    ));
                    errs.push(PathElement::new(
                        vec![(cx - cap, hi), (cx + cap, hi)],
                        BLACK.stroke_width(1),
                    ));
                }
            }
            chart.draw_series(bars)?.label(name.as_str());
            chart.draw_series(errs)?;
        }
        let entries: Vec<(String, Mark)> = self
            .series
            .iter()
            .enumerate()
            .map(|(s, name)| {
                (
                    name.clone(),
                    Mark::Box(rgb(SERIES_COLOURS[s % SERIES_COLOURS.len()])),
                )
            })
            .collect();
        draw_legend(&legend, &self.legend_heading, &entries, 80)?;
        Ok(())
    }
}

/// Write a bar chart as DIR/STEM.png and DIR/STEM.svg.
pub fn bar_chart(dir: &Path, stem: &str, chart: &BarChart) -> Result<Vec<PathBuf>, FigureError> {
    render(chart, dir, stem)
}

// ------------------------------------------------------------ 3D paths

#[derive(Clone, Debug)]
pub struct PoiMark {
    /// 1, 2 or 3 (Type III = alert).
    pub kind: u8,
    pub x: f64,
    pub y: f64,
    pub h: f64,
}

#[derive(Clone, Debug)]
pub struct Track {
    pub label: String,
    /// (time in slots, [x, y, h]) at every segment boundary.
    pub points: Vec<(f64, [f64; 3])>,
    /// Collect segments: (start slot, end slot, position).
    pub collects: Vec<(f64, f64, [f64; 3])>,
}

/// What the 3D-paths and altitude figures show.
#[derive(Clone, Debug)]
pub struct PathsFigure {
    pub title: String,
    pub width_m: f64,
    pub height_m: f64,
    pub h_top: f64,
    pub slots: f64,
    /// [x_min, y_min, x_max, y_max, height].
    pub buildings: Vec<[f64; 5]>,
    pub pois: Vec<PoiMark>,
    pub tracks: Vec<Track>,
}

impl PathsFigure {
    /// The `n` UAVs of `plan` with the most collecting time, over `sc`'s map.
    pub fn from_plan(sc: &Scenario, plan: &Plan, n: usize, title: &str) -> Self {
        let dt = sc.params.dt_s;
        let mut ranked: Vec<(f64, &fortune_model::plan::UavPlan)> = plan
            .uavs
            .iter()
            .filter(|u| !u.segments.is_empty())
            .map(|u| {
                let c: f64 = u
                    .segments
                    .iter()
                    .filter(|s| s.kind == SegmentKind::Collect)
                    .map(|s| s.duration())
                    .sum();
                (c, u)
            })
            .collect();
        ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.uav.0.cmp(&b.1.uav.0)));
        ranked.truncate(n);
        ranked.sort_by_key(|(_, u)| u.uav.0);
        let mut h_top = sc.params.h_max;
        let tracks = ranked
            .iter()
            .map(|(c, u)| {
                let mut points = Vec::new();
                let mut collects = Vec::new();
                for (i, s) in u.segments.iter().enumerate() {
                    if i == 0 {
                        points.push((s.t0 / dt, s.from));
                    }
                    points.push((s.t1 / dt, s.to));
                    h_top = h_top.max(s.from[2]).max(s.to[2]);
                    if s.kind == SegmentKind::Collect {
                        collects.push((s.t0 / dt, s.t1 / dt, s.from));
                    }
                }
                Track {
                    label: format!("UAV {} ({:.1} slots collecting)", u.uav.0, c / dt),
                    points,
                    collects,
                }
            })
            .collect();
        let mut pois: Vec<PoiMark> = sc
            .pois
            .iter()
            .map(|p| PoiMark {
                kind: match p.kind {
                    PoiKind::TypeI => 1,
                    PoiKind::TypeII => 2,
                },
                x: p.x,
                y: p.y,
                h: p.h_poi,
            })
            .collect();
        pois.extend(sc.alerts.iter().map(|a| PoiMark {
            kind: 3,
            x: a.x,
            y: a.y,
            h: a.h,
        }));
        for b in &sc.buildings {
            h_top = h_top.max(b.height_m);
        }
        Self {
            title: title.to_string(),
            width_m: sc.map.width_m,
            height_m: sc.map.height_m,
            h_top,
            slots: sc.params.slots as f64,
            buildings: sc
                .buildings
                .iter()
                .map(|b| [b.x_min, b.y_min, b.x_max, b.y_max, b.height_m])
                .collect(),
            pois,
            tracks,
        }
    }

    fn path_colour(i: usize) -> RGBColor {
        rgb(PATH_COLOURS[i % PATH_COLOURS.len()])
    }

    fn legend_entries(&self, with_map: bool) -> Vec<(String, Mark)> {
        let mut e: Vec<(String, Mark)> = self
            .tracks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.label.clone(), Mark::Line(Self::path_colour(i), 3)))
            .collect();
        if with_map {
            e.push(("collection point".into(), Mark::Cross(rgb(0x333333))));
            e.push(("Type-I PoI".into(), Mark::Dot(rgb(TYPE_I))));
            e.push(("Type-II PoI".into(), Mark::Dot(rgb(TYPE_II))));
            e.push(("Type-III PoI (alert)".into(), Mark::Triangle(rgb(TYPE_III))));
            e.push(("building".into(), Mark::Building));
        } else {
            e.push(("collecting (thick)".into(), Mark::Line(rgb(0x333333), 7)));
        }
        e
    }
}

struct Paths3d<'a>(&'a PathsFigure);

impl Figure for Paths3d<'_> {
    fn size(&self) -> (u32, u32) {
        (1250, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let f = self.0;
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(920);
        let h_top = (f.h_top * 1.05).max(1.0);
        let mut chart = ChartBuilder::on(&main)
            .caption(&f.title, (FONT, 22).into_font().color(&BLACK))
            .margin(20)
            .build_cartesian_3d(0.0..f.width_m, 0.0..h_top, 0.0..f.height_m)?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.65;
            pb.pitch = 0.45;
            pb.scale = 0.78;
            pb.into_matrix()
        });
        let fmt = |v: &f64| format!("{v:.0}");
        chart
            .configure_axes()
            .label_style((FONT, 14))
            .light_grid_style(BLACK.mix(0.06))
            .bold_grid_style(BLACK.mix(0.15))
            .max_light_lines(1)
            .x_labels(6)
            .y_labels(5)
            .z_labels(6)
            .x_formatter(&fmt)
            .y_formatter(&fmt)
            .z_formatter(&fmt)
            .draw()?;
        // Axis names (plotters' 3D axes have no descriptions of their own).
        let axis_font = (FONT, 18).into_font().color(&BLACK);
        chart.draw_series([
            Text::new(
                "x (m)",
                (f.width_m * 0.45, 0.0, 1.2 * f.height_m),
                axis_font.clone(),
            ),
            Text::new(
                "y (m)",
                (1.12 * f.width_m, 0.0, f.height_m * 0.5),
                axis_font.clone(),
            ),
            Text::new(
                "h (m)",
                (0.0, h_top * 1.08, -0.02 * f.height_m),
                axis_font.clone(),
            ),
        ])?;
        // Buildings as boxes (faint faces, darker edges).
        chart.draw_series(f.buildings.iter().map(|b| {
            Cubiod::new(
                [(b[0], 0.0, b[1]), (b[2], b[4], b[3])],
                rgb(0x999999).mix(0.18).filled(),
                rgb(0x666666).mix(0.7).stroke_width(1),
            )
        }))?;
        // PoIs by type: a drop line to the ground and a marker at sensing height.
        for (kind, colour) in [(1u8, TYPE_I), (2, TYPE_II), (3, TYPE_III)] {
            let c = rgb(colour);
            let pts: Vec<&PoiMark> = f.pois.iter().filter(|p| p.kind == kind).collect();
            if kind == 3 {
                // Alerts are many: small markers, no drop lines.
                chart.draw_series(
                    pts.iter()
                        .map(|p| TriangleMarker::new((p.x, p.h, p.y), 5, c.mix(0.75).filled())),
                )?;
            } else {
                chart.draw_series(pts.iter().map(|p| {
                    PathElement::new(vec![(p.x, 0.0, p.y), (p.x, p.h, p.y)], c.mix(0.6))
                }))?;
                chart.draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p.x, p.h, p.y), 6, c.filled())),
                )?;
            }
        }
        // Trajectories and their collection points.
        for (i, t) in f.tracks.iter().enumerate() {
            let c = PathsFigure::path_colour(i);
            chart.draw_series(LineSeries::new(
                t.points.iter().map(|(_, p)| (p[0], p[2], p[1])),
                c.stroke_width(2),
            ))?;
            chart.draw_series(
                t.collects
                    .iter()
                    .map(|(_, _, p)| Cross::new((p[0], p[2], p[1]), 6, c.stroke_width(3))),
            )?;
        }
        draw_legend(&legend, "legend", &f.legend_entries(true), 80)?;
        Ok(())
    }
}

struct Altitude<'a>(&'a PathsFigure);

impl Figure for Altitude<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let f = self.0;
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(880);
        let t_end = f
            .tracks
            .iter()
            .flat_map(|t| t.points.iter().map(|p| p.0))
            .fold(0.0f64, f64::max);
        let x_hi = (t_end * 1.03).max(1.0).min(f.slots.max(1.0));
        let h_top = (f.h_top * 1.08).max(1.0);
        let mut chart = ChartBuilder::on(&main)
            .caption(
                format!("{} — altitude over time", f.title),
                (FONT, 20).into_font().color(&BLACK),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x_hi, 0.0..h_top)?;
        chart
            .configure_mesh()
            .x_desc("time (slots)")
            .y_desc("altitude h (m)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        for (i, t) in f.tracks.iter().enumerate() {
            let c = PathsFigure::path_colour(i);
            chart.draw_series(LineSeries::new(
                t.points.iter().map(|(s, p)| (*s, p[2])),
                c.stroke_width(2),
            ))?;
            chart.draw_series(t.collects.iter().map(|(a, b, p)| {
                PathElement::new(vec![(*a, p[2]), (*b, p[2])], c.stroke_width(7))
            }))?;
        }
        draw_legend(&legend, "UAV", &f.legend_entries(false), 80)?;
        Ok(())
    }
}

/// Write the 3D paths figure as DIR/STEM.png and DIR/STEM.svg.
pub fn paths_3d(dir: &Path, stem: &str, fig: &PathsFigure) -> Result<Vec<PathBuf>, FigureError> {
    render(&Paths3d(fig), dir, stem)
}

/// Write the altitude-over-time figure as DIR/STEM.png and DIR/STEM.svg.
pub fn altitude(dir: &Path, stem: &str, fig: &PathsFigure) -> Result<Vec<PathBuf>, FigureError> {
    render(&Altitude(fig), dir, stem)
}

// ------------------------------------------------------------ `fortune plot`

/// The parts of a mission record the figures need. Read on its own rather
/// than as a whole `MissionRecord`: the other sections are not needed, and
/// the alert decisions of current records repeat the key `reason` (the
/// flattened decision and the record both have one), which the derived
/// `MissionRecord` deserializer rejects as a duplicate field.
#[derive(Clone, Debug, serde::Deserialize)]
pub struct MissionView {
    pub scenario: String,
    pub offline_method: String,
    pub online_method: String,
    pub seed: u64,
    pub realised: Plan,
}

impl From<&MissionRecord> for MissionView {
    fn from(r: &MissionRecord) -> Self {
        Self {
            scenario: r.scenario.clone(),
            offline_method: r.offline_method.clone(),
            online_method: r.online_method.clone(),
            seed: r.seed,
            realised: r.realised.clone(),
        }
    }
}

/// A mission that cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("--uavs must be at least 1")]
    NoUavs,
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("{}: invalid mission record: {msg}", path.display())]
    Record { path: PathBuf, msg: String },
    #[error("{} is a record of scenario '{record_of}', but {} is scenario '{scenario_name}'", record.display(), scenario.display())]
    OtherScenario {
        record: PathBuf,
        record_of: String,
        scenario: PathBuf,
        scenario_name: String,
    },
    #[error("{}: realised trajectories do not fit {}: {msg}", record.display(), scenario.display())]
    Misfit {
        record: PathBuf,
        scenario: PathBuf,
        msg: String,
    },
    #[error(transparent)]
    Figure(#[from] FigureError),
}

impl UserError for PlotError {
    fn is_bad_input(&self) -> bool {
        match self {
            Self::Input(e) => e.is_bad_input(),
            Self::Figure(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

pub fn load_record(path: &Path) -> Result<MissionView, PlotError> {
    let text = inputs::read_text(path, "mission record")?;
    serde_json::from_str(&text).map_err(|e| PlotError::Record {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })
}

/// The 3D paths and altitude figures of one mission, written into `dir`.
pub fn mission_figures(
    sc: &Scenario,
    rec: &MissionView,
    n: usize,
    dir: &Path,
    stem_prefix: &str,
) -> Result<Vec<PathBuf>, FigureError> {
    let title = format!(
        "{} + {} mission on {} (seed {}): {} UAVs with most collecting time",
        rec.offline_method,
        rec.online_method,
        rec.scenario,
        rec.seed,
        n.min(rec.realised.uavs.len())
    );
    let fig = PathsFigure::from_plan(sc, &rec.realised, n, &title);
    let mut files = paths_3d(dir, &format!("{stem_prefix}paths_3d"), &fig)?;
    files.extend(altitude(dir, &format!("{stem_prefix}altitude"), &fig)?);
    Ok(files)
}

/// `fortune plot mission`: the 3D paths and altitude figures of the `uavs`
/// UAVs with the most collecting time in `record`, drawn on `scenario`,
/// written into `out`.
pub fn plot_mission(
    record: &Path,
    scenario: &Path,
    out: &Path,
    uavs: usize,
) -> Result<PlotReport, PlotError> {
    if uavs == 0 {
        return Err(PlotError::NoUavs);
    }
    let rec = load_record(record)?;
    let sc = inputs::load_scenario(scenario)?;
    if rec.scenario != sc.name {
        return Err(PlotError::OtherScenario {
            record: record.to_path_buf(),
            record_of: rec.scenario,
            scenario: scenario.to_path_buf(),
            scenario_name: sc.name,
        });
    }
    rec.realised.check(&sc).map_err(|e| PlotError::Misfit {
        record: record.to_path_buf(),
        scenario: scenario.to_path_buf(),
        msg: e.to_string(),
    })?;
    let files = mission_figures(&sc, &rec, uavs, out, "")?;
    Ok(PlotReport {
        record: record.display().to_string(),
        figures: files.iter().map(|p| p.display().to_string()).collect(),
    })
}

// ------------------------------------------------------ forecast (Fig. 2)

/// One series-day of forecasts, like the paper's Fig. 2.
pub struct ForecastFigure {
    pub title: String,
    /// The day's counts before 06:00 (5-minute steps from midnight).
    pub history: Vec<f64>,
    /// First step of the forecast horizon (72 = 06:00).
    pub origin: usize,
    /// True counts over the horizon.
    pub truth: Vec<f64>,
    /// (name, predicted counts over the horizon).
    pub predictions: Vec<(String, Vec<f64>)>,
    pub o_star: f64,
}

impl Figure for ForecastFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(900);
        let hours = |step: usize| step as f64 * 5.0 / 60.0;
        let end = self.origin + self.truth.len();
        let y_top = self
            .history
            .iter()
            .chain(&self.truth)
            .chain(self.predictions.iter().flat_map(|p| p.1.iter()))
            .chain(std::iter::once(&self.o_star))
            .fold(1.0f64, |a, &b| a.max(b))
            * 1.1;
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, (FONT, 20).into_font().color(&BLACK))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..hours(end), 0.0..y_top)?;
        chart
            .configure_mesh()
            .x_desc("time of day (h)")
            .y_desc("vehicles per 5 minutes")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        let grey = rgb(0x7f7f7f);
        chart.draw_series(LineSeries::new(
            self.history.iter().enumerate().map(|(k, &c)| (hours(k), c)),
            grey.stroke_width(2),
        ))?;
        let at = |k: usize, c: f64| (hours(self.origin + k), c);
        chart.draw_series(LineSeries::new(
            self.truth.iter().enumerate().map(|(k, &c)| at(k, c)),
            BLACK.stroke_width(3),
        ))?;
        let colours = [
            rgb(SERIES_COLOURS[0]),
            rgb(SERIES_COLOURS[1]),
            rgb(SERIES_COLOURS[2]),
            rgb(SERIES_COLOURS[3]),
        ];
        for (i, (_, p)) in self.predictions.iter().enumerate() {
            chart.draw_series(LineSeries::new(
                p.iter().enumerate().map(|(k, &c)| at(k, c)),
                colours[i % colours.len()].stroke_width(2),
            ))?;
        }
        let o = rgb(TYPE_II);
        chart.draw_series(DashedLineSeries::new(
            vec![(0.0, self.o_star), (hours(end), self.o_star)],
            8,
            6,
            o.stroke_width(2),
        ))?;
        let mut entries = vec![
            ("history (this day)".to_string(), Mark::Line(grey, 2)),
            ("truth".to_string(), Mark::Line(BLACK, 3)),
        ];
        for (i, (name, _)) in self.predictions.iter().enumerate() {
            entries.push((name.clone(), Mark::Line(colours[i % colours.len()], 2)));
        }
        entries.push((format!("o* = {:.1}", self.o_star), Mark::Line(o, 2)));
        draw_legend(&legend, "series", &entries, 80)?;
        Ok(())
    }
}

/// Write a forecast figure as DIR/STEM.png and DIR/STEM.svg.
pub fn forecast(dir: &Path, stem: &str, fig: &ForecastFigure) -> Result<Vec<PathBuf>, FigureError> {
    render(fig, dir, stem)
}

// ------------------------------------------------------ probabilistic Module A

/// (model, bins as (mean p, observed frequency, forecasts in the bin)).
pub type ReliabilityCurve = (String, Vec<(f64, f64, usize)>);

/// A reliability diagram: observed frequency of activity against the mean
/// forecast P(active), per bin, one curve per model.
#[derive(Clone, Debug)]
pub struct ReliabilityFigure {
    pub title: String,
    pub curves: Vec<ReliabilityCurve>,
}

impl Figure for ReliabilityFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(720);
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, (FONT, 20).into_font().color(&BLACK))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("forecast P(active) (bin mean)")
            .y_desc("observed frequency of active steps")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .draw()?;
        let grey = rgb(0x999999);
        chart.draw_series(DashedLineSeries::new(
            vec![(0.0, 0.0), (1.0, 1.0)],
            8,
            6,
            grey.stroke_width(2),
        ))?;
        let mut entries = vec![("perfect calibration".to_string(), Mark::Line(grey, 2))];
        for (i, (name, bins)) in self.curves.iter().enumerate() {
            let c = rgb(SERIES_COLOURS[i % SERIES_COLOURS.len()]);
            let pts: Vec<(f64, f64)> = bins
                .iter()
                .filter(|b| b.2 > 0 && b.0.is_finite() && b.1.is_finite())
                .map(|b| (b.0, b.1))
                .collect();
            chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?;
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
            entries.push((name.clone(), Mark::Line(c, 2)));
        }
        draw_legend(&legend, "model", &entries, 80)?;
        Ok(())
    }
}

/// Write a reliability diagram as DIR/STEM.png and DIR/STEM.svg.
pub fn reliability(
    dir: &Path,
    stem: &str,
    fig: &ReliabilityFigure,
) -> Result<Vec<PathBuf>, FigureError> {
    render(fig, dir, stem)
}

/// Fig. 2 with the forecast distribution: counts with the quantile band
/// above, P(active) against the true windows below.
#[derive(Clone, Debug)]
pub struct ProbForecastFigure {
    pub title: String,
    pub model: String,
    /// The day's counts before 06:00.
    pub history: Vec<f64>,
    /// First step of the horizon (72 = 06:00).
    pub origin: usize,
    pub truth: Vec<f64>,
    pub point: Vec<f64>,
    /// Per step: the 5, 25, 75 and 95 % quantiles of the counts.
    pub band: Vec<[f64; 4]>,
    pub p_active: Vec<f64>,
    /// Steps inside the true windows.
    pub true_active: Vec<bool>,
    pub o_star: f64,
}

impl Figure for ProbForecastFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(900);
        let (top, bottom) = main.split_vertically(520);
        let hours = |step: f64| step * 5.0 / 60.0;
        let n = self.truth.len();
        let (x0, x1) = (
            hours(self.origin as f64 - 24.0),
            hours((self.origin + n) as f64),
        );
        let y_top = self
            .history
            .iter()
            .chain(&self.truth)
            .chain(&self.point)
            .chain(self.band.iter().map(|b| &b[3]))
            .chain(std::iter::once(&self.o_star))
            .fold(1.0f64, |a, &b| a.max(b))
            * 1.1;
        let mut chart = ChartBuilder::on(&top)
            .caption(&self.title, (FONT, 20).into_font().color(&BLACK))
            .margin(15)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..y_top)?;
        chart
            .configure_mesh()
            .y_desc("vehicles per 5 minutes")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()?;
        let at = |k: usize| hours((self.origin + k) as f64);
        let blue = rgb(SERIES_COLOURS[1]);
        for (lo, hi, alpha) in [(0usize, 3usize, 0.15), (1, 2, 0.3)] {
            let mut poly: Vec<(f64, f64)> = self
                .band
                .iter()
                .enumerate()
                .map(|(k, b)| (at(k), b[hi]))
                .collect();
            poly.extend(
                self.band
                    .iter()
                    .enumerate()
                    .rev()
                    .map(|(k, b)| (at(k), b[lo])),
            );
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                blue.mix(alpha).filled(),
            )))?;
        }
        let grey = rgb(0x7f7f7f);
        let first = self.history.len().saturating_sub(24);
        chart.draw_series(LineSeries::new(
            self.history
                .iter()
                .enumerate()
                .skip(first)
                .map(|(k, &c)| (hours(k as f64), c)),
            grey.stroke_width(2),
        ))?;
        chart.draw_series(LineSeries::new(
            self.truth.iter().enumerate().map(|(k, &c)| (at(k), c)),
            BLACK.stroke_width(3),
        ))?;
        chart.draw_series(LineSeries::new(
            self.point.iter().enumerate().map(|(k, &c)| (at(k), c)),
            blue.stroke_width(2),
        ))?;
        let o = rgb(TYPE_II);
        chart.draw_series(DashedLineSeries::new(
            vec![(x0, self.o_star), (x1, self.o_star)],
            8,
            6,
            o.stroke_width(2),
        ))?;
        let mut lower = ChartBuilder::on(&bottom)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..1.0)?;
        lower
            .configure_mesh()
            .x_desc("time of day (h)")
            .y_desc("P(active)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_labels(3)
            .draw()?;
        let truth_c = rgb(0x2ca02c);
        lower.draw_series(
            self.true_active
                .iter()
                .enumerate()
                .filter(|(_, a)| **a)
                .map(|(k, _)| {
                    Rectangle::new(
                        [(at(k) - hours(0.5), 0.0), (at(k) + hours(0.5), 1.0)],
                        truth_c.mix(0.2).filled(),
                    )
                }),
        )?;
        lower.draw_series(
            AreaSeries::new(
                self.p_active.iter().enumerate().map(|(k, &p)| (at(k), p)),
                0.0,
                blue.mix(0.35),
            )
            .border_style(blue.stroke_width(2)),
        )?;
        let entries = vec![
            ("history (this day)".to_string(), Mark::Line(grey, 2)),
            ("truth".to_string(), Mark::Line(BLACK, 3)),
            (format!("{} point", self.model), Mark::Line(blue, 2)),
            ("25-75 % band".to_string(), Mark::Box(tint(blue, 0.45))),
            ("5-95 % band".to_string(), Mark::Box(tint(blue, 0.15))),
            (format!("o* = {:.1}", self.o_star), Mark::Line(o, 2)),
            ("P(active)".to_string(), Mark::Box(tint(blue, 0.35))),
            ("true window".to_string(), Mark::Box(tint(truth_c, 0.2))),
        ];
        draw_legend(&legend, "series", &entries, 80)?;
        Ok(())
    }
}

/// `c` at opacity `a` over white, as the legend's opaque swatch.
fn tint(c: RGBColor, a: f64) -> RGBColor {
    let m = |v: u8| (f64::from(v) * a + 255.0 * (1.0 - a)).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// Write a probabilistic forecast figure as DIR/STEM.png and DIR/STEM.svg.
pub fn prob_forecast(
    dir: &Path,
    stem: &str,
    fig: &ProbForecastFigure,
) -> Result<Vec<PathBuf>, FigureError> {
    render(fig, dir, stem)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn font_or_skip() -> bool {
        match ensure_font() {
            Ok(()) => true,
            Err(e) => {
                if std::env::var_os("CI").is_some() {
                    panic!("CI is set and no font is available: {e}");
                }
                eprintln!("note: skipping figure test, {e}");
                false
            }
        }
    }

    fn non_empty(files: &[PathBuf]) {
        assert_eq!(files.len(), 2);
        for f in files {
            let len = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
            assert!(len > 0, "{} missing or empty", f.display());
        }
    }

    #[test]
    fn renders_tiny_bar_chart_and_3d_paths() {
        if !font_or_skip() {
            return;
        }
        let dir = std::env::temp_dir().join(format!("fortune-figures-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let bars = BarChart {
            title: "tiny".into(),
            x_desc: "preset".into(),
            y_desc: "rate".into(),
            groups: vec!["a".into(), "b".into()],
            series: vec!["m1".into(), "m2".into()],
            mean: vec![vec![0.5, 0.9], vec![0.7, f64::NAN]],
            std: vec![vec![0.1, 0.05], vec![0.0, 0.0]],
            rate: true,
            legend_heading: "method".into(),
            note: "note".into(),
        };
        non_empty(&bar_chart(&dir, "bars", &bars).unwrap());
        let fig = PathsFigure {
            title: "tiny paths".into(),
            width_m: 1000.0,
            height_m: 800.0,
            h_top: 120.0,
            slots: 10.0,
            buildings: vec![[100.0, 100.0, 200.0, 250.0, 60.0]],
            pois: vec![
                PoiMark {
                    kind: 1,
                    x: 300.0,
                    y: 300.0,
                    h: 10.0,
                },
                PoiMark {
                    kind: 2,
                    x: 600.0,
                    y: 200.0,
                    h: 20.0,
                },
                PoiMark {
                    kind: 3,
                    x: 800.0,
                    y: 700.0,
                    h: 0.0,
                },
            ],
            tracks: vec![Track {
                label: "UAV 0".into(),
                points: vec![
                    (0.0, [0.0, 0.0, 0.0]),
                    (1.0, [0.0, 0.0, 80.0]),
                    (4.0, [300.0, 300.0, 80.0]),
                    (6.0, [300.0, 300.0, 80.0]),
                    (9.0, [0.0, 0.0, 0.0]),
                ],
                collects: vec![(4.0, 6.0, [300.0, 300.0, 80.0])],
            }],
        };
        non_empty(&paths_3d(&dir, "paths", &fig).unwrap());
        non_empty(&altitude(&dir, "alt", &fig).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `fortune bench soak`: RSS of every process over the soak with the
/// kills marked, and the alert → decision p99 per window.
#[derive(Clone, Debug)]
pub struct SoakFigure {
    pub title: String,
    /// Per process: (minute, MiB) samples.
    pub rss: Vec<(String, Vec<(f64, f64)>)>,
    /// Minutes at which a process was killed, with its name.
    pub kills: Vec<(f64, String)>,
    /// Per window: (first minute, last minute, p99 ms).
    pub p99: Vec<(f64, f64, f64)>,
}

impl Figure for SoakFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (main, legend) = root.split_horizontally(950);
        let (top, bottom) = main.split_vertically(500);
        let x1 = self
            .rss
            .iter()
            .flat_map(|(_, v)| v.iter().map(|p| p.0))
            .chain(self.p99.iter().map(|w| w.1))
            .fold(1.0f64, f64::max);
        let y_top = self
            .rss
            .iter()
            .flat_map(|(_, v)| v.iter().map(|p| p.1))
            .fold(1.0f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&top)
            .caption(&self.title, (FONT, 20).into_font().color(&BLACK))
            .margin(15)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x1, 0.0..y_top)?;
        chart
            .configure_mesh()
            .y_desc("RSS, MiB")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| minutes(*v, x1))
            .draw()?;
        for (t, _) in &self.kills {
            chart.draw_series(LineSeries::new(
                [(*t, 0.0), (*t, y_top)],
                rgb(TYPE_III).stroke_width(1),
            ))?;
        }
        let mut marks = Vec::new();
        for (i, (name, pts)) in self.rss.iter().enumerate() {
            let c = rgb(SERIES_COLOURS[i % SERIES_COLOURS.len()]);
            // Every mission starts fresh processes (as does a restart): the
            // line falls back between missions by design.
            chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
            marks.push((name.clone(), Mark::Line(c, 2)));
        }
        marks.push(("kill -9".to_string(), Mark::Line(rgb(TYPE_III), 1)));
        let p_top = self.p99.iter().map(|w| w.2).fold(1.0f64, f64::max) * 1.2;
        let mut chart = ChartBuilder::on(&bottom)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x1, 0.0..p_top)?;
        chart
            .configure_mesh()
            .x_desc("minutes into the soak")
            .y_desc("alert → decision p99, ms")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(rgb(0xf0f0f0))
            .bold_line_style(rgb(0xdddddd))
            .x_label_formatter(&|v| minutes(*v, x1))
            .draw()?;
        let bar = tint(rgb(SERIES_COLOURS[1]), 0.5);
        chart.draw_series(
            self.p99
                .iter()
                .map(|&(a, b, p)| Rectangle::new([(a, 0.0), (b, p)], bar.filled())),
        )?;
        marks.push(("p99 per window".into(), Mark::Box(bar)));
        draw_legend(&legend, "processes", &marks, 20)?;
        Ok(())
    }
}

/// Whole minutes on a long axis, tenths on a short one.
fn minutes(v: f64, span: f64) -> String {
    if span >= 10.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

pub fn soak(dir: &Path, stem: &str, fig: &SoakFigure) -> Result<Vec<PathBuf>, FigureError> {
    render(fig, dir, stem)
}
