//! A uniform spatial hash grid over robot positions: neighbour queries in time proportional to
//! the neighbours, so a world step costs about linear time in the number of robots.

use rustc_hash::FxHashMap;

use super::geometry::P2;

/// Robots bucketed by cell.
#[derive(Debug, Clone)]
pub struct Grid {
    cell: f64,
    // Fx, not SipHash: a camera frame looks up dozens of cells, and the keys are our own.
    cells: FxHashMap<(i32, i32), Vec<usize>>,
}

impl Grid {
    /// An empty grid with square cells of side `cell` metres (> 0).
    pub fn new(cell: f64) -> Self {
        Self {
            cell: cell.max(1e-3),
            cells: FxHashMap::default(),
        }
    }

    fn key(&self, p: P2) -> (i32, i32) {
        (
            (p.x / self.cell).floor() as i32,
            (p.y / self.cell).floor() as i32,
        )
    }

    /// Rebuilds the grid from positions (index = robot).
    pub fn rebuild(&mut self, positions: impl IntoIterator<Item = P2>) {
        for bucket in self.cells.values_mut() {
            bucket.clear();
        }
        for (i, p) in positions.into_iter().enumerate() {
            let k = self.key(p);
            self.cells.entry(k).or_default().push(i);
        }
    }

    /// Calls `f` with every robot whose cell is within `radius` of `p` (a superset of the robots
    /// within `radius`; callers check the exact distance). Order is deterministic.
    pub fn near(&self, p: P2, radius: f64, mut f: impl FnMut(usize)) {
        let (cx, cy) = self.key(p);
        let r = (radius / self.cell).ceil() as i32;
        for dx in -r..=r {
            for dy in -r..=r {
                if let Some(bucket) = self.cells.get(&(cx + dx, cy + dy)) {
                    bucket.iter().copied().for_each(&mut f);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_every_robot_in_range() {
        let pts: Vec<P2> = (0..400)
            .map(|i| P2::new((i % 20) as f64 * 0.7, (i / 20) as f64 * 0.9))
            .collect();
        let mut grid = Grid::new(2.0);
        grid.rebuild(pts.iter().copied());
        let centre = P2::new(5.0, 5.0);
        let mut found: Vec<usize> = Vec::new();
        grid.near(centre, 3.0, |i| {
            if pts[i].dist(centre) <= 3.0 {
                found.push(i);
            }
        });
        found.sort();
        let brute: Vec<usize> = (0..pts.len())
            .filter(|&i| pts[i].dist(centre) <= 3.0)
            .collect();
        assert_eq!(found, brute);
    }
}
