//! A uniform spatial grid over robot positions: neighbour queries in time proportional to the
//! neighbours, so a world step costs about linear time in the number of robots.
//!
//! The grid is one array of (cell, robot) sorted row by row, not a hash map of buckets: a query's
//! cells in one row are one contiguous run of it, found by two binary searches, so a query
//! costs a few searches a row instead of a hash lookup a cell, and reads memory in order.
//! Robots move little between steps, so the array stays nearly sorted and re-sorting it (an
//! adaptive merge sort) costs about one pass.

use super::geometry::P2;

/// Robots bucketed by cell.
#[derive(Debug, Clone)]
pub struct Grid {
    cell: f64,
    /// (packed cell, robot), sorted: by row, then column, then robot.
    entries: Vec<(u64, usize)>,
    /// The rows that hold robots (`rows.0 > rows.1` when empty).
    rows: (i32, i32),
}

/// An i32 as a u32 that sorts in the same order.
fn ordered(v: i32) -> u64 {
    (v as u32 ^ 0x8000_0000) as u64
}

/// A cell as one u64 that sorts row-major.
fn pack(column: i32, row: i32) -> u64 {
    (ordered(row) << 32) | ordered(column)
}

/// The cell of `p` in a grid of side `cell`: (column, row).
fn cell_of(cell: f64, p: P2) -> (i32, i32) {
    ((p.x / cell).floor() as i32, (p.y / cell).floor() as i32)
}

impl Grid {
    /// An empty grid with square cells of side `cell` metres (> 0).
    pub fn new(cell: f64) -> Self {
        Self {
            cell: cell.max(1e-3),
            entries: Vec::new(),
            rows: (0, -1),
        }
    }

    fn key(&self, p: P2) -> (i32, i32) {
        cell_of(self.cell, p)
    }

    /// Rebuilds the grid from the positions of robots `0..n`.
    pub fn rebuild(&mut self, n: usize, position: impl Fn(usize) -> P2) {
        if self.entries.len() == n {
            // The previous order: nearly sorted, as robots cross few cell borders a step.
            let cell = self.cell;
            for e in &mut self.entries {
                let (cx, cy) = cell_of(cell, position(e.1));
                e.0 = pack(cx, cy);
            }
        } else {
            self.entries.clear();
            for i in 0..n {
                let (cx, cy) = self.key(position(i));
                self.entries.push((pack(cx, cy), i));
            }
        }
        // Stable and adaptive: about one pass over a nearly sorted array. Keys are unique.
        self.entries.sort();
        let row = |e: &(u64, usize)| ((e.0 >> 32) as u32 ^ 0x8000_0000) as i32;
        self.rows = match (self.entries.first(), self.entries.last()) {
            (Some(first), Some(last)) => (row(first), row(last)),
            _ => (0, -1),
        };
    }

    /// Calls `f` with every robot whose cell is within `radius` of `p` (a superset of the robots
    /// within `radius`; callers check the exact distance). Order is deterministic: by cell, row
    /// by row, then by robot.
    pub fn near(&self, p: P2, radius: f64, mut f: impl FnMut(usize)) {
        let (cx, cy) = self.key(p);
        let r = (radius / self.cell).ceil() as i32;
        if r < 0 {
            return;
        }
        let (cx, cy, r) = (cx as i64, cy as i64, r as i64);
        let first_row = (cy - r).max(self.rows.0 as i64);
        let last_row = (cy + r).min(self.rows.1 as i64);
        let clamp = |v: i64| v.clamp(i32::MIN as i64, i32::MAX as i64) as i32;
        let (west, east) = (clamp(cx - r), clamp(cx + r));
        let mut from = 0;
        for row in first_row..=last_row {
            let (lo, hi) = (pack(west, row as i32), pack(east, row as i32));
            // Rows ascend, so each row's run starts after the previous one's.
            let rest = &self.entries[from..];
            let start = from + rest.partition_point(|e| e.0 < lo);
            let end = start + self.entries[start..].partition_point(|e| e.0 <= hi);
            for e in &self.entries[start..end] {
                f(e.1);
            }
            from = end;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(pts: &[P2], centre: P2, radius: f64) -> Vec<usize> {
        (0..pts.len())
            .filter(|&i| pts[i].dist(centre) <= radius)
            .collect()
    }

    fn found(grid: &Grid, pts: &[P2], centre: P2, radius: f64) -> Vec<usize> {
        let mut found: Vec<usize> = Vec::new();
        grid.near(centre, radius, |i| {
            if pts[i].dist(centre) <= radius {
                found.push(i);
            }
        });
        found.sort();
        found
    }

    #[test]
    fn finds_every_robot_in_range() {
        let pts: Vec<P2> = (0..400)
            .map(|i| P2::new((i % 20) as f64 * 0.7, (i / 20) as f64 * 0.9))
            .collect();
        let mut grid = Grid::new(2.0);
        grid.rebuild(pts.len(), |i| pts[i]);
        let centre = P2::new(5.0, 5.0);
        assert_eq!(found(&grid, &pts, centre, 3.0), brute(&pts, centre, 3.0));
    }

    /// Random clouds (negative coordinates, cell borders, far outliers), rebuilt as the points
    /// move, queried at random centres and radii: always every point in range, each once.
    #[test]
    fn random_clouds_moving_points_and_far_queries() {
        let mut rng = super::super::noise::Noise::new(7, 0, 0);
        for case in 0..40 {
            let n = (rng.uniform() * 300.0) as usize;
            let spread = [1.0, 10.0, 100.0, 1e4][case % 4];
            let mut pts: Vec<P2> = (0..n)
                .map(|_| P2::new(rng.range(-spread, spread), rng.range(-spread, spread)))
                .collect();
            let mut grid = Grid::new(rng.range(0.5, 5.0));
            grid.rebuild(pts.len(), |i| pts[i]);
            for _ in 0..3 {
                for p in &mut pts {
                    p.x += rng.range(-2.0, 2.0);
                    p.y += rng.range(-2.0, 2.0);
                }
                grid.rebuild(pts.len(), |i| pts[i]);
                for _ in 0..20 {
                    let centre = P2::new(rng.range(-spread, spread), rng.range(-spread, spread));
                    let radius = rng.range(0.0, spread);
                    let mut seen = vec![0u32; pts.len()];
                    grid.near(centre, radius, |i| seen[i] += 1);
                    assert!(seen.iter().all(|&c| c <= 1), "each robot once");
                    assert_eq!(
                        found(&grid, &pts, centre, radius),
                        brute(&pts, centre, radius)
                    );
                }
            }
        }
    }

    #[test]
    fn an_empty_grid_and_a_negative_radius_find_nothing() {
        let mut grid = Grid::new(1.0);
        grid.rebuild(0, |_| P2::default());
        grid.near(P2::default(), 5.0, |_| panic!("empty"));
        grid.rebuild(1, |_| P2::default());
        grid.near(P2::default(), -1.0, |_| panic!("negative radius"));
        let mut n = 0;
        grid.near(P2::default(), 0.0, |_| n += 1);
        assert_eq!(n, 1);
    }
}
