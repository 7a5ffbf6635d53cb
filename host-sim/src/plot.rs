//! Plots people would rather look at than read: SVG, through plotters.

use std::path::Path;

use anyhow::anyhow;
use plotters::prelude::*;

use crate::sim::Simulation;
use crate::world::geometry::Obstacle;

/// The colours of series and robots, in turn.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plot: {e}")
}

/// The smallest box holding `points`: (x min, x max, y min, y max); `None` for no points.
pub fn extent(points: impl IntoIterator<Item = (f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    points.into_iter().fold(None, |b, (x, y)| {
        Some(
            b.map_or((x, x, y, y), |(x0, x1, y0, y1): (f64, f64, f64, f64)| {
                (x0.min(x), x1.max(x), y0.min(y), y1.max(y))
            }),
        )
    })
}

/// The chart of a map: x and y in metres.
pub type MapChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws static obstacles: discs filled grey, walls as thick lines.
///
/// # Errors
/// The drawing fails.
pub fn draw_obstacles(chart: &mut MapChart<'_, '_>, obstacles: &[Obstacle]) -> anyhow::Result<()> {
    for o in obstacles {
        match *o {
            Obstacle::Circle { centre, radius } => {
                let ring: Vec<(f64, f64)> = (0..=48)
                    .map(|k| {
                        let a = k as f64 / 48.0 * std::f64::consts::TAU;
                        (centre.x + radius * a.cos(), centre.y + radius * a.sin())
                    })
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        ring,
                        BLACK.mix(0.35).filled(),
                    )))
                    .map_err(err)?;
            }
            Obstacle::Wall { a, b } => {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(a.x, a.y), (b.x, b.y)],
                        BLACK.stroke_width(3),
                    )))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Every robot's true path with its start (◇) and end (●), the obstacles, and the final
/// formation (as the paper's Figs. 4, 5 and 10).
///
/// # Errors
/// The file cannot be written.
pub fn trajectories(sim: &Simulation, path: &Path) -> anyhow::Result<()> {
    let rows = &sim.metrics.trajectories;
    if rows.is_empty() {
        return Ok(());
    }
    let corners = sim.world.obstacles.iter().flat_map(|o| {
        let (a, b) = o.bounds();
        [(a.x, a.y), (b.x, b.y)]
    });
    let Some((x0, x1, y0, y1)) = extent(rows.iter().map(|r| (r.truth.0, r.truth.1)).chain(corners))
    else {
        return Ok(());
    };
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (w, h) = ((x1 - x0) + 2.0 * pad, (y1 - y0) + 2.0 * pad);
    let px = 900u32;
    let py = ((px as f64 * h / w).clamp(300.0, 1200.0)) as u32;
    let root = SVGBackend::new(path, (px, py)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: trajectories", sim.scenario.name),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), (y0 - pad)..(y1 + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    draw_obstacles(&mut chart, &sim.world.obstacles)?;
    for robot in &sim.robots {
        let colour = PALETTE[robot.index % PALETTE.len()];
        let path: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.robot == robot.index)
            .map(|r| (r.truth.0, r.truth.1))
            .collect();
        let (Some(&start), Some(&end)) = (path.first(), path.last()) else {
            continue;
        };
        let series = chart
            .draw_series(LineSeries::new(path, colour.stroke_width(1)))
            .map_err(err)?;
        if sim.robots.len() <= 12 {
            series.label(robot.name.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
        }
        let d = 0.012 * w;
        let diamond = vec![
            (start.0 - d, start.1),
            (start.0, start.1 + d),
            (start.0 + d, start.1),
            (start.0, start.1 - d),
            (start.0 - d, start.1),
        ];
        chart
            .draw_series(std::iter::once(PathElement::new(
                diamond,
                colour.stroke_width(2),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Circle::new(end, 4, colour.filled())))
            .map_err(err)?;
    }
    // Where the protocol's state x̄ = k x̂ ended: the formation in the paper's sense.
    let formation = sim.scenario.mode == crate::scenario::Mode::Formation;
    let bars: Vec<(f64, f64)> = sim
        .robots
        .iter()
        .filter(|_| formation)
        .filter_map(|r| {
            let out = r.last.as_ref()?;
            let k = crate::sim::factor(r.alpha, out.validity as f64);
            Some((out.estimate.x as f64 * k, out.estimate.y as f64 * k))
        })
        .collect();
    if formation {
        chart
            .draw_series(
                bars.into_iter()
                    .map(|p| Circle::new(p, 5, BLACK.stroke_width(1))),
            )
            .map_err(err)?
            .label("final x̄ = k·x̂ (the protocol's state)")
            .legend(|(x, y)| Circle::new((x + 8, y), 5, BLACK.stroke_width(1)));
    }
    if formation || sim.robots.len() <= 12 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// The formation error over time, in the paper's sense (x̄) and from true positions, log scale.
///
/// # Errors
/// The file cannot be written.
pub fn formation_error(sim: &Simulation, path: &Path) -> anyhow::Result<()> {
    let s = &sim.metrics.series;
    let bar: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|p| p.error_bar.map(|e| (p.t, e.max(1e-4))))
        .collect();
    let truth: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|p| p.error_true.map(|e| (p.t, e.max(1e-4))))
        .collect();
    if bar.is_empty() {
        return Ok(());
    }
    let t1 = s.last().map_or(1.0, |p| p.t).max(1.0);
    let top = bar.iter().chain(&truth).map(|p| p.1).fold(0.1, f64::max) * 1.5;
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: formation error", sim.scenario.name),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..t1, (1e-3f64..top).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("error (m)")
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(bar, PALETTE[0].stroke_width(2)))
        .map_err(err)?
        .label("x̄ - f disagreement (the paper's sense)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], PALETTE[0].stroke_width(2)));
    chart
        .draw_series(LineSeries::new(truth, PALETTE[1].stroke_width(1)))
        .map_err(err)?
        .label("true positions")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], PALETTE[1].stroke_width(2)));
    for (t, shape) in &sim.metrics.formations {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(*t, 1e-3), (*t, top)],
                BLACK.mix(0.3),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{shape:?}"),
                (*t, top / 1.4),
                ("sans-serif", 12),
            )))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A line plot of `(x, y)` series, for F over time and calibration curves.
///
/// # Errors
/// The file cannot be written.
pub fn lines(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> anyhow::Result<()> {
    let pts = series.iter().flat_map(|s| s.1.iter());
    let Some((x0, x1, y0, y1)) = extent(pts.copied()) else {
        return Ok(());
    };
    let pad = 0.05 * (y1 - y0).max(1e-3);
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-6), (y0 - pad)..(y1 + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
