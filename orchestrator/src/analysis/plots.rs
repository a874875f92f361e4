//! `trajectories.png` and `errors.png`, the analogues of the paper's Fig. 2 (a)-(d): a
//! reader sees the paths, the formation and its sensing links at a few instants, and the
//! errors and rigidity against time, without reading numbers.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use swarm_model::geometry::LOG10_DET_FLOOR;
use swarm_model::{Scenario, SensingRange, Vec3};
use swarm_world::{RunSummary, TimeSeries};

pub(crate) const FONT: &str = "sans-serif";
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No usable font: the message says which were looked for.
    #[error("{0}")]
    Font(String),
    #[error("no time series rows to plot")]
    NoRows,
    #[error("time series has no column {0}")]
    NoColumn(String),
    /// plotters' own error, as it tells it (its type is generic over the backend).
    #[error("{0}")]
    Draw(String),
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: png::EncodingError,
    },
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(e.to_string())
    }
}

/// Plots draw text with a TrueType font from the system, registered once per process.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static FONT_READY: OnceLock<Result<(), String>> = OnceLock::new();
    FONT_READY
        .get_or_init(|| {
            let path = FONT_PATHS
                .iter()
                .find(|p| Path::new(p).exists())
                .ok_or_else(|| {
                    format!(
                        "no TrueType font found (looked for {}); install fonts-dejavu-core",
                        FONT_PATHS.join(", ")
                    )
                })?;
            let bytes = std::fs::read(path).map_err(|e| format!("cannot read font {path}: {e}"))?;
            // The font lives as long as the process: plotters keeps a 'static reference.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font(FONT, FontStyle::Normal, bytes)
                .map_err(|_| format!("{path} is not a usable TrueType font"))
        })
        .clone()
        .map_err(PlotError::Font)
}

/// A plot's canvas: plotters draws into `draw`'s area, an RGB buffer of `size` pixels, which is
/// then written to `path` as an 8-bit RGB PNG.
pub(crate) fn draw_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    let (width, height) = size;
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw(&root)?;
        root.present()?;
    }
    let write = || -> Result<(), png::EncodingError> {
        let file = std::io::BufWriter::new(std::fs::File::create(path)?);
        let mut encoder = png::Encoder::new(file, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&pixels)?;
        writer.finish()
    };
    write().map_err(|source| PlotError::Write {
        path: path.to_path_buf(),
        source,
    })
}

fn agent_colour(k: usize, leader: bool, leader_rank: usize) -> RGBColor {
    if leader {
        return [RGBColor(214, 39, 40), RGBColor(31, 119, 180)][leader_rank % 2];
    }
    let palette = [
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(255, 127, 14),
        RGBColor(127, 127, 127),
    ];
    palette[k % palette.len()]
}

type Chart<'a> = ChartContext<
    'a,
    BitMapBackend<'a>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_legend(chart: &mut Chart<'_>, position: SeriesLabelPosition) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .position(position)
        .draw()?;
    Ok(())
}

struct Columns {
    t: usize,
    /// Each agent's horizontal and vertical column in the plot's view.
    xy: Vec<(usize, usize)>,
    /// Each agent's position columns (`z` in a scenario in space), for the sensing links.
    position: Vec<[Option<usize>; 3]>,
}

/// Which plane a trajectory plot shows: seen from above (`x`, `y`), or in space from the side
/// (`x`, `z`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Top,
    Side,
}

/// The position columns' axes, in order.
const AXES: [&str; 3] = ["x", "y", "z"];

impl View {
    /// The index in [`AXES`] of the plot's vertical axis.
    fn vertical(self) -> usize {
        match self {
            View::Top => 1,
            View::Side => 2,
        }
    }

    /// The plot's file name.
    pub fn file(self) -> &'static str {
        match self {
            View::Top => "trajectories.png",
            View::Side => "trajectories-side.png",
        }
    }

    /// The views a scenario's trajectories are drawn in.
    pub fn of(scenario: &Scenario) -> &'static [View] {
        match scenario.dimension {
            swarm_model::Dimension::Plane => &[View::Top],
            swarm_model::Dimension::Space => &[View::Top, View::Side],
        }
    }
}

fn columns(scenario: &Scenario, series: &TimeSeries, view: View) -> Result<Columns, PlotError> {
    let index = series.index();
    let position: Vec<[Option<usize>; 3]> = scenario
        .agents
        .iter()
        .map(|a| AXES.map(|axis| index.get(&format!("{axis}_{}", a.id))))
        .collect();
    // The plotted pair, x and the view's vertical axis, must be in the file.
    let missing = |k: usize, id: u32| PlotError::NoColumn(format!("{}_{id}", AXES[k]));
    let mut xy = Vec::with_capacity(position.len());
    for (a, p) in scenario.agents.iter().zip(&position) {
        let v = view.vertical();
        xy.push((
            p[0].ok_or_else(|| missing(0, a.id))?,
            p[v].ok_or_else(|| missing(v, a.id))?,
        ));
    }
    let t = index
        .get("t")
        .ok_or_else(|| PlotError::NoColumn("t".to_string()))?;
    Ok(Columns { t, xy, position })
}

/// Swarms larger than this get one legend entry for all followers.
const LEGEND_PER_AGENT_MAX: usize = 24;
/// ... and larger than this no id labels on followers.
const ID_LABELS_MAX: usize = 100;

/// Row closest to time `t`.
fn row_at(series: &TimeSeries, tcol: usize, t: f64) -> usize {
    let mut best = 0;
    for (k, r) in series.rows.iter().enumerate() {
        if (r[tcol] - t).abs() < (series.rows[best][tcol] - t).abs() {
            best = k;
        }
    }
    best
}

/// The obstacles, grey, as the view sees them: from above a ball or a cylinder is a disc and a
/// box its rectangle; from the side a ball is a disc, a box its rectangle and a cylinder (of
/// unbounded height) a band over the plot's whole height `vertical`.
fn draw_obstacles(
    chart: &mut Chart<'_>,
    obstacles: &[swarm_model::obstacles::Obstacle],
    view: View,
    vertical: (f64, f64),
) -> Result<(), PlotError> {
    use swarm_model::obstacles::Obstacle;
    let grey = RGBColor(150, 150, 150).mix(0.6).filled();
    let v = view.vertical();
    let disc = |x: f64, y: f64, r: f64| {
        (0..48).map(move |k| {
            let a = k as f64 * std::f64::consts::TAU / 48.0;
            (x + r * a.cos(), y + r * a.sin())
        })
    };
    for o in obstacles {
        match *o {
            Obstacle::Ball { centre, radius } => {
                let points: Vec<(f64, f64)> = disc(centre.x, centre[v], radius).collect();
                chart.draw_series([Polygon::new(points, grey)])?;
            }
            Obstacle::Cylinder { axis, radius } if view == View::Top => {
                let points: Vec<(f64, f64)> = disc(axis[0], axis[1], radius).collect();
                chart.draw_series([Polygon::new(points, grey)])?;
            }
            Obstacle::Cylinder { axis, radius } => {
                let corners = [
                    (axis[0] - radius, vertical.0),
                    (axis[0] + radius, vertical.1),
                ];
                chart.draw_series([Rectangle::new(corners, grey)])?;
            }
            Obstacle::Box { min, max } => {
                chart.draw_series([Rectangle::new([(min.x, min[v]), (max.x, max[v])], grey)])?;
            }
        }
    }
    Ok(())
}

pub fn plot_trajectories(
    scenario: &Scenario,
    series: &TimeSeries,
    summary: &RunSummary,
    view: View,
    path: &Path,
) -> Result<(), PlotError> {
    ensure_font()?;
    if series.rows.is_empty() {
        return Err(PlotError::NoRows);
    }
    let c = columns(scenario, series, view)?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for r in &series.rows {
        for &(xc, yc) in &c.xy {
            x0 = x0.min(r[xc]);
            x1 = x1.max(r[xc]);
            y0 = y0.min(r[yc]);
            y1 = y1.max(r[yc]);
        }
    }
    let pad = 0.08 * (x1 - x0).max(y1 - y0).max(1e-3);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // Equal scales on both axes, so bearings look like bearings.
    let width = 1600u32;
    let plot_h = ((y1 - y0) / (x1 - x0) * (width as f64 - 120.0)).clamp(300.0, 1400.0);
    let height = plot_h as u32 + 140;
    draw_png(path, (width, height), |root| {
        root.fill(&WHITE)?;
        let end = series.rows.last().expect("rows")[c.t];
        let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{}: paths, formation and sensing links at marked instants (rigidity maintenance {}){}",
                scenario.name,
                if scenario.controller.rigidity_maintenance { "on" } else { "off" },
                if view == View::Side { ", seen from the side" } else { "" }
            ),
            (FONT, 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc(format!("{} (m)", AXES[view.vertical()]))
            .label_style((FONT, 16))
            .draw()?;

        draw_obstacles(&mut chart, &scenario.obstacles, view, (y0, y1))?;

        // Instants: start, thirds, end, and the first reference-link break if there was one.
        let mut instants = vec![0.0, end / 3.0, 2.0 * end / 3.0, end];
        if let Some(b) = summary.reference_link_breaks.first() {
            instants.push(b.t);
        }
        instants.sort_by(f64::total_cmp);
        instants.dedup_by(|a, b| (*a - *b).abs() < 0.05 * end);
        let range = SensingRange::new(scenario.sensing.lambda);
        for &t in &instants {
            let r = &series.rows[row_at(series, c.t, t)];
            let pos: Vec<(f64, f64)> = c.xy.iter().map(|&(xc, yc)| (r[xc], r[yc])).collect();
            let at = |column: Option<usize>| column.map_or(0.0, |k| r[k]);
            let points: Vec<Vec3> = c
                .position
                .iter()
                .map(|&[x, y, z]| Vec3::new(at(x), at(y), at(z)))
                .collect();
            for (i, j) in range.edges(&points) {
                chart.draw_series(LineSeries::new(
                    [pos[i], pos[j]],
                    RGBColor(200, 200, 200).stroke_width(1),
                ))?;
            }
            for (i, a) in scenario.agents.iter().enumerate() {
                if let Some(refs) = a.references {
                    for j in refs.indices {
                        let broken = !range.senses(points[i], points[j]);
                        let style = if broken {
                            RED.stroke_width(3)
                        } else {
                            BLACK.mix(0.6).stroke_width(2)
                        };
                        chart.draw_series(LineSeries::new([pos[i], pos[j]], style))?;
                    }
                }
            }
            let label_y = pos.iter().map(|p| p.1).fold(f64::MIN, f64::max);
            let label_x = pos.iter().map(|p| p.0).sum::<f64>() / pos.len() as f64;
            chart.draw_series([Text::new(
                format!("t = {t:.1} s"),
                (label_x - 0.25, label_y + 0.6 * pad),
                (FONT, 18),
            )])?;
        }

        // A large swarm keeps the picture and drops what would bury it: one legend entry for all
        // followers, ids only on the leaders, smaller markers.
        let n = scenario.agents.len();
        let crowded = n > LEGEND_PER_AGENT_MAX;
        let labelled = n <= ID_LABELS_MAX;
        let marker = if labelled { 5 } else { 3 };
        let mut first_follower = true;
        let mut leader_rank = 0;
        for (k, a) in scenario.agents.iter().enumerate() {
            let colour = agent_colour(k, a.is_leader(), leader_rank);
            leader_rank += usize::from(a.is_leader());
            let (xc, yc) = c.xy[k];
            let width = if a.is_leader() { 4 } else { 2 };
            let line = chart.draw_series(LineSeries::new(
                series.rows.iter().map(|r| (r[xc], r[yc])),
                colour.stroke_width(width),
            ))?;
            let label = match (a.is_leader(), crowded) {
                (true, _) => Some(format!("leader {}", a.id)),
                (false, false) => Some(format!("follower {}", a.id)),
                (false, true) if first_follower => Some(format!("followers ({})", n - leader_rank)),
                (false, true) => None,
            };
            first_follower &= a.is_leader();
            if let Some(label) = label {
                line.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(width))
                });
            }
            for &t in &instants {
                let r = &series.rows[row_at(series, c.t, t)];
                let p = (r[xc], r[yc]);
                if a.is_leader() {
                    chart.draw_series([Rectangle::new(
                        [(p.0 - 0.04, p.1 - 0.04), (p.0 + 0.04, p.1 + 0.04)],
                        colour.filled(),
                    )])?;
                } else {
                    chart.draw_series([Circle::new(p, marker, colour.filled())])?;
                }
            }
            if !labelled && !a.is_leader() {
                continue;
            }
            let last = series.rows.last().expect("rows");
            chart.draw_series([Text::new(
                a.id.to_string(),
                (last[xc] + 0.05, last[yc] + 0.05),
                (FONT, 16),
            )])?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })
}

pub fn plot_errors(
    scenario: &Scenario,
    series: &TimeSeries,
    summary: &RunSummary,
    path: &Path,
) -> Result<(), PlotError> {
    ensure_font()?;
    if series.rows.is_empty() {
        return Err(PlotError::NoRows);
    }
    let t_end = series.rows.last().expect("rows")[0].max(1e-9);
    draw_png(path, (1400, 1100), |root| {
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(40);
        title.draw(&Text::new(
            format!(
            "{}: errors and rigidity (shaded: B_ff numerically singular; rigidity maintenance {})",
            scenario.name,
            if scenario.controller.rigidity_maintenance {
                "on"
            } else {
                "off"
            }
        ),
            (20, 10),
            (FONT, 22),
        ))?;
        let panels = body.split_evenly((3, 1));
        let specs: [(&str, usize, &str); 3] = [
            ("formation error, mean (m)", 1, "formation error"),
            ("bearing error, mean", 2, "bearing error"),
            ("log10 |det B_ff|", 3, "log10 |det B_ff|"),
        ];
        for (panel, (ylabel, col, name)) in panels.iter().zip(specs) {
            let values: Vec<(f64, f64)> = series.rows.iter().map(|r| (r[0], r[col])).collect();
            let (mut lo, mut hi) = values
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v.1), h.max(v.1)));
            if col == 3 {
                lo -= 0.5;
                hi += 0.5;
            } else {
                lo = 0.0;
                hi = (hi * 1.1).max(1e-6);
            }
            let mut chart = ChartBuilder::on(panel)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..t_end, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(ylabel)
                .label_style((FONT, 15))
                .draw()?;
            for [a, b] in &summary.rigidity_lost_intervals {
                chart.draw_series([Rectangle::new(
                    [(*a, lo), (*b, hi)],
                    RGBColor(255, 200, 200).filled(),
                )])?;
            }
            chart
                .draw_series(LineSeries::new(values, BLUE.stroke_width(2)))?
                .label(name)
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
            if col == 3 {
                chart
                    .draw_series(LineSeries::new(
                        [(0.0, LOG10_DET_FLOOR), (t_end, LOG10_DET_FLOOR)],
                        BLACK.mix(0.5),
                    ))?
                    .label(format!("floor ({LOG10_DET_FLOOR}): numerically zero"))
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}
