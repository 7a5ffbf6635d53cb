//! The crowd benchmark's plots, per scene: both runners' trajectories side by side, and the
//! distribution of arrival times (the share of robots arrived over time).

use std::path::Path;

use anyhow::anyhow;
use plotters::prelude::*;

use super::SceneRun;
use super::measure::Course;
use crate::plot::{PALETTE, draw_obstacles, extent};

/// Each robot's path: (x, y) points.
type Trails = Vec<Vec<(f64, f64)>>;

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plot: {e}")
}

/// Writes `<scene>_trajectories.svg` and `<scene>_arrivals.svg` into `dir`.
///
/// # Errors
/// A file cannot be written.
pub fn scene(run: &SceneRun, dir: &Path) -> anyhow::Result<()> {
    let name = &run.figures.scene;
    trajectories(
        &dir.join(format!("{name}_trajectories.svg")),
        name,
        &run.course,
        &[("hetform", &run.hetform_trails), ("ORCA", &run.orca_trails)],
    )?;
    arrivals(
        &dir.join(format!("{name}_arrivals.svg")),
        name,
        run.course.len(),
        run.figures.hetform.ended_s.max(run.figures.orca.ended_s),
        &[
            ("hetform", &run.figures.hetform.arrival_s),
            ("ORCA", &run.figures.orca.arrival_s),
        ],
    )
}

/// One panel a runner: every robot's path (start ◦, goal ×), the obstacles.
fn trajectories(
    path: &Path,
    name: &str,
    course: &Course,
    runs: &[(&str, &Trails)],
) -> anyhow::Result<()> {
    let corners = course.obstacles.iter().flat_map(|o| {
        let (a, b) = o.bounds();
        [(a.x, a.y), (b.x, b.y)]
    });
    let points = course
        .start
        .iter()
        .chain(&course.goal)
        .map(|p| (p.x, p.y))
        .chain(corners)
        .chain(
            runs.iter()
                .flat_map(|(_, trails)| trails.iter().flatten().copied()),
        );
    let Some((x0, x1, y0, y1)) = extent(points) else {
        return Ok(());
    };
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (w, h) = ((x1 - x0) + 2.0 * pad, (y1 - y0) + 2.0 * pad);
    let panel = 600u32;
    let height = ((panel as f64 * h / w).clamp(300.0, 900.0)) as u32 + 40;
    let root = SVGBackend::new(path, (panel * runs.len() as u32, height)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, runs.len()));
    for (area, (runner, trails)) in panels.iter().zip(runs) {
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{name}: {runner}"), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), (y0 - pad)..(y1 + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(err)?;
        draw_obstacles(&mut chart, &course.obstacles)?;
        for (i, trail) in trails.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    trail.iter().copied(),
                    colour.stroke_width(1),
                ))
                .map_err(err)?;
            let s = course.start[i];
            let g = course.goal[i];
            chart
                .draw_series(std::iter::once(Circle::new(
                    (s.x, s.y),
                    3,
                    colour.stroke_width(1),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Cross::new(
                    (g.x, g.y),
                    3,
                    colour.stroke_width(1),
                )))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// The share of the robots arrived over time, one step line a runner.
/// The runs ended at `end` seconds, the later of the two.
fn arrivals(
    path: &Path,
    name: &str,
    robots: usize,
    end: f64,
    runs: &[(&str, &Vec<f64>)],
) -> anyhow::Result<()> {
    let t1 = end.max(1.0);
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{name}: arrival times"), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..t1, 0f64..1.05)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("share of robots arrived")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    for (k, (runner, times)) in runs.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let n = robots.max(1) as f64;
        let mut steps = vec![(0.0, 0.0)];
        for (j, &t) in times.iter().enumerate() {
            steps.push((t, j as f64 / n));
            steps.push((t, (j + 1) as f64 / n));
        }
        steps.push((t1, times.len() as f64 / n));
        chart
            .draw_series(LineSeries::new(steps, colour.stroke_width(2)))
            .map_err(err)?
            .label(format!("{runner}: {} of {robots}", times.len()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
