//! Formations (Definition 3 of the paper): one offset f_i per place, in the formation's own frame.
//!
//! The formation frame has +x along the direction of travel and +y to its left; its origin is the
//! formation's centre c. A team is *in formation* when every robot i sits at c + R(ψ) f_i, where
//! ψ is the formation's heading in the world and R(ψ) the rotation by ψ ([`Rotation`]).
//!
//! Every generated shape is **centred** (the offsets sum to zero, so c is the team's centroid),
//! and its places are numbered in **reading order**: front to back, then left to right. With that
//! rule the four-robot diamond of Section 4.2 comes out as the paper labels it: R1 at the front
//! and R4 at the back on one diagonal, R2 (left) and R3 (right) on the other. Custom offsets are
//! kept exactly as given.
//!
//! The shapes, for n robots and a scale s (the spacing between neighbouring places):
//!
//! | shape | places |
//! | --- | --- |
//! | line | side by side across the heading, s apart |
//! | column | one behind another along the heading, s apart |
//! | circle | evenly on a circle whose chord between neighbours is s |
//! | rectangle | evenly (arc length s) on the perimeter of a rectangle, long side along the heading, with sides in a whole ratio a:b so that for even n every corner is a place (8 robots: 3:1, two columns of four, the paper's Fig. 5) |
//! | diamond | evenly (arc length s) on the perimeter of a square turned 45°, a corner pointing ahead (8 robots: the four corners and the four side midpoints, Fig. 5; 4 robots: the corners, Section 4.2) |
//! | triangle | an equilateral triangle pointing ahead: its corners, then the other robots spread evenly over its sides, the two flanks always equal (symmetric about the heading); the side is s times (1 + the most robots between two corners), so on the fullest side neighbours are s apart |
//! | wedge | a V pointing ahead: an apex and two arms swept back at 45°, s apart along each arm, filled left and right in turn |
//! | grid | a square grid, rows across the heading, s apart, front to back; a short last row is centred |
//!
//! For 1 robot every shape is the single place (0, 0); for 2, shapes that need three corners
//! (rectangle, triangle) degrade to a line.

use core::f32::consts::{FRAC_1_SQRT_2, PI, TAU};
use core::fmt;

use crate::config::MAX_ROBOTS;
use crate::geometry::{Vec2, norm};
use protocol::Shape;

/// Two places closer than this (metres) are the same place: one millimetre, the wire resolution
/// of a [`protocol::Coord`], so distinct offsets stay distinct after a radio round trip.
pub const MIN_SEPARATION: f32 = 1e-3;

/// Largest |x| or |y| of an offset (metres): inside the ±1048 m range of a [`protocol::Coord`].
pub const MAX_OFFSET: f32 = 1000.0;

/// Smallest scale (metres): ten times [`MIN_SEPARATION`], so places never merge in rounding.
pub const MIN_SCALE: f32 = 1e-2;

/// Largest scale (metres).
pub const MAX_SCALE: f32 = 100.0;

/// Why a formation could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormationError {
    /// No places at all.
    Empty,
    /// More places than [`MAX_ROBOTS`].
    TooMany {
        /// How many were asked for.
        requested: usize,
    },
    /// The scale is NaN, infinite or outside [`MIN_SCALE`]..=[`MAX_SCALE`].
    BadScale,
    /// An offset is NaN or infinite.
    NonFinite {
        /// Index of the offset.
        index: u8,
    },
    /// An offset lies beyond [`MAX_OFFSET`].
    OutOfRange {
        /// Index of the offset.
        index: u8,
    },
    /// Two offsets are closer than [`MIN_SEPARATION`] (Definition 3 needs f_i ≠ f_j).
    Duplicate {
        /// Index of the first.
        first: u8,
        /// Index of the second.
        second: u8,
    },
    /// [`Shape::Custom`] has no generator: use [`Formation::custom`].
    CustomNeedsOffsets,
}

impl fmt::Display for FormationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "a formation needs at least one place"),
            Self::TooMany { requested } => {
                write!(f, "{requested} places, more than MAX_ROBOTS = {MAX_ROBOTS}")
            }
            Self::BadScale => write!(
                f,
                "scale must be finite and within {MIN_SCALE}..={MAX_SCALE} m"
            ),
            Self::NonFinite { index } => write!(f, "offset {index} is NaN or infinite"),
            Self::OutOfRange { index } => {
                write!(f, "offset {index} is farther than {MAX_OFFSET} m")
            }
            Self::Duplicate { first, second } => write!(
                f,
                "offsets {first} and {second} are closer than {MIN_SEPARATION} m"
            ),
            Self::CustomNeedsOffsets => write!(f, "a custom formation needs explicit offsets"),
        }
    }
}

impl core::error::Error for FormationError {}

/// The rotation from the formation frame to the world frame for a heading ψ: sin and cos are
/// computed once, so turning all of a formation's offsets costs four multiplications each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation {
    cos: f32,
    sin: f32,
}

impl Rotation {
    /// No rotation (heading 0: the formation's +x is the world's +x).
    pub const IDENTITY: Self = Self { cos: 1.0, sin: 0.0 };

    /// The rotation by `heading` radians (counter-clockwise). A NaN or infinite heading gives
    /// [`Rotation::IDENTITY`], so that no NaN can reach an offset.
    pub fn new(heading: f32) -> Self {
        if !heading.is_finite() {
            return Self::IDENTITY;
        }
        let (sin, cos) = crate::fastmath::sin_cos(heading);
        Self { cos, sin }
    }

    /// `v` turned by this rotation.
    pub fn apply(&self, v: Vec2) -> Vec2 {
        Vec2::new(
            self.cos * v.x - self.sin * v.y,
            self.sin * v.x + self.cos * v.y,
        )
    }

    /// `v` turned back (world to formation frame).
    pub fn apply_inverse(&self, v: Vec2) -> Vec2 {
        Vec2::new(
            self.cos * v.x + self.sin * v.y,
            -self.sin * v.x + self.cos * v.y,
        )
    }
}

/// A formation: up to [`MAX_ROBOTS`] distinct offsets f_i in the formation frame (Definition 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    shape: Shape,
    scale: f32,
    offsets: heapless::Vec<Vec2, MAX_ROBOTS>,
}

impl Formation {
    /// The formation `shape` for `n` robots with neighbour spacing `scale` metres.
    ///
    /// # Errors
    /// [`FormationError::Empty`] for n = 0, [`FormationError::TooMany`] beyond [`MAX_ROBOTS`],
    /// [`FormationError::BadScale`], [`FormationError::CustomNeedsOffsets`] for
    /// [`Shape::Custom`], and [`FormationError::OutOfRange`] if the shape would not fit the wire
    /// range (a very large scale with many robots).
    pub fn new(shape: Shape, n: usize, scale: f32) -> Result<Self, FormationError> {
        if n == 0 {
            return Err(FormationError::Empty);
        }
        if n > MAX_ROBOTS {
            return Err(FormationError::TooMany { requested: n });
        }
        if !(scale.is_finite() && (MIN_SCALE..=MAX_SCALE).contains(&scale)) {
            return Err(FormationError::BadScale);
        }
        let mut offsets = heapless::Vec::new();
        match shape {
            Shape::Custom => return Err(FormationError::CustomNeedsOffsets),
            _ if n == 1 => push_all(&mut offsets, core::iter::once(Vec2::zeros())),
            Shape::Line => line(&mut offsets, n, scale),
            Shape::Column => column(&mut offsets, n, scale),
            Shape::Circle => circle(&mut offsets, n, scale),
            Shape::Rectangle | Shape::Triangle if n == 2 => line(&mut offsets, n, scale),
            Shape::Rectangle => rectangle(&mut offsets, n, scale),
            Shape::Diamond => diamond(&mut offsets, n, scale),
            Shape::Triangle => triangle(&mut offsets, n, scale),
            Shape::Wedge => wedge(&mut offsets, n, scale),
            Shape::Grid => grid(&mut offsets, n, scale),
        }
        centre(&mut offsets);
        reading_order(&mut offsets);
        validate(&offsets)?;
        Ok(Self {
            shape,
            scale,
            offsets,
        })
    }

    /// A [`Shape::Custom`] formation with exactly these offsets (not re-centred).
    ///
    /// # Errors
    /// [`FormationError::Empty`], [`FormationError::TooMany`], [`FormationError::NonFinite`],
    /// [`FormationError::OutOfRange`], [`FormationError::Duplicate`].
    pub fn custom(offsets: &[Vec2]) -> Result<Self, FormationError> {
        if offsets.is_empty() {
            return Err(FormationError::Empty);
        }
        let stored = heapless::Vec::from_slice(offsets).map_err(|_| FormationError::TooMany {
            requested: offsets.len(),
        })?;
        validate(&stored)?;
        Ok(Self {
            shape: Shape::Custom,
            scale: 0.0,
            offsets: stored,
        })
    }

    /// The shape this was generated as ([`Shape::Custom`] for explicit offsets).
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// The neighbour spacing it was generated with, metres (0 for custom offsets).
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// How many places.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Whether there are no places (never true for a constructed formation).
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// All offsets, in the formation frame, in place order.
    pub fn offsets(&self) -> &[Vec2] {
        &self.offsets
    }

    /// Offset of place `i` in the formation frame.
    pub fn offset(&self, i: usize) -> Option<Vec2> {
        self.offsets.get(i).copied()
    }

    /// Offset of place `i` in the world frame, for a formation whose heading gives `rotation`.
    pub fn world_offset(&self, i: usize, rotation: &Rotation) -> Option<Vec2> {
        self.offsets.get(i).map(|&f| rotation.apply(f))
    }

    /// Writes the world-frame offsets for a formation heading of `heading` radians into `out`;
    /// returns how many were written (the shorter of `out` and the formation).
    pub fn world_offsets(&self, heading: f32, out: &mut [Vec2]) -> usize {
        let rotation = Rotation::new(heading);
        let mut written = 0;
        for (slot, &f) in out.iter_mut().zip(self.offsets.iter()) {
            *slot = rotation.apply(f);
            written += 1;
        }
        written
    }
}

fn push_all(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, points: impl Iterator<Item = Vec2>) {
    for p in points {
        // n <= MAX_ROBOTS is checked by the caller and every generator yields exactly n points.
        if out.push(p).is_err() {
            break;
        }
    }
}

fn line(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    let mid = (n as f32 - 1.0) * 0.5;
    push_all(out, (0..n).map(|k| Vec2::new(0.0, (mid - k as f32) * s)));
}

fn column(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    let mid = (n as f32 - 1.0) * 0.5;
    push_all(out, (0..n).map(|k| Vec2::new((mid - k as f32) * s, 0.0)));
}

fn circle(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    // Chord between neighbours = 2 R sin(π/n) = s.
    let radius = s / (2.0 * crate::fastmath::sin_cos(PI / n as f32).0);
    push_all(
        out,
        (0..n).map(|k| {
            let (sin, cos) = crate::fastmath::sin_cos(TAU * k as f32 / n as f32);
            Vec2::new(radius * cos, radius * sin)
        }),
    );
}

/// n points spaced evenly by arc length around the closed polygon `corners`, starting at the
/// first corner.
fn around(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, corners: &[Vec2], n: usize) {
    let m = corners.len();
    let edge = |e: usize| (corners[e], corners[(e + 1) % m]);
    let perimeter: f32 = (0..m).map(|e| norm(edge(e).1 - edge(e).0)).sum();
    push_all(
        out,
        (0..n).map(|k| {
            let mut t = perimeter * k as f32 / n as f32;
            for e in 0..m {
                let (a, b) = edge(e);
                let len = norm(b - a);
                if t < len || e == m - 1 {
                    return a + (b - a) * (t / len).min(1.0);
                }
                t -= len;
            }
            corners[0]
        }),
    );
}

fn rectangle(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    // Sides a:b (a along the heading), a + b = n/2, b ≈ n/8: for even n the perimeter n·s is
    // 2(a + b)·s, so the corners land on places.
    let half = (n / 2).max(2);
    let b = (crate::fastmath::round(half as f32 / 4.0) as usize).clamp(1, half - 1);
    let a = half - b;
    let unit = n as f32 * s / (2.0 * half as f32);
    let (w, h) = (a as f32 * unit * 0.5, b as f32 * unit * 0.5);
    let corners = [
        Vec2::new(w, h),
        Vec2::new(-w, h),
        Vec2::new(-w, -h),
        Vec2::new(w, -h),
    ];
    around(out, &corners, n);
}

fn diamond(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    let side = n as f32 * s / 4.0;
    let r = side * FRAC_1_SQRT_2; // centre to corner of a square of side `side`
    let corners = [
        Vec2::new(r, 0.0),
        Vec2::new(0.0, r),
        Vec2::new(-r, 0.0),
        Vec2::new(0.0, -r),
    ];
    around(out, &corners, n);
}

fn triangle(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    // Corners first, then the n - 3 others on the sides, left and right side kept equal so that
    // the shape is symmetric about the heading; the base takes what is left.
    let extra = n - 3;
    let arm = extra / 3 + usize::from(extra % 3 == 2);
    let base = extra - 2 * arm;
    let side = s * (1 + arm.max(base)) as f32;
    let apex = Vec2::zeros();
    let rear_left = Vec2::new(-side * 0.866_025_4, side * 0.5);
    let rear_right = Vec2::new(-side * 0.866_025_4, -side * 0.5);
    let along = |a: Vec2, b: Vec2, count: usize| {
        (1..=count).map(move |j| a + (b - a) * (j as f32 / (count + 1) as f32))
    };
    push_all(
        out,
        [apex, rear_left, rear_right]
            .into_iter()
            .chain(along(apex, rear_left, arm))
            .chain(along(apex, rear_right, arm))
            .chain(along(rear_left, rear_right, base)),
    );
}

fn wedge(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    push_all(
        out,
        (0..n).map(|k| {
            let m = k.div_ceil(2) as f32 * s * FRAC_1_SQRT_2;
            let side = if k % 2 == 1 { 1.0 } else { -1.0 };
            Vec2::new(-m, side * m)
        }),
    );
}

fn grid(out: &mut heapless::Vec<Vec2, MAX_ROBOTS>, n: usize, s: f32) {
    let mut cols = 1;
    while cols * cols < n {
        cols += 1;
    }
    push_all(
        out,
        (0..n).map(|k| {
            let (row, col) = (k / cols, k % cols);
            let in_row = (n - row * cols).min(cols);
            let mid = (in_row as f32 - 1.0) * 0.5;
            Vec2::new(-(row as f32) * s, (mid - col as f32) * s)
        }),
    );
}

fn centre(offsets: &mut [Vec2]) {
    if offsets.is_empty() {
        return;
    }
    let mean = offsets.iter().fold(Vec2::zeros(), |acc, f| acc + f) / offsets.len() as f32;
    for f in offsets.iter_mut() {
        *f -= mean;
        // Snap rounding noise to exact zeros, so symmetric shapes stay exactly symmetric.
        if f.x.abs() < 1e-6 {
            f.x = 0.0;
        }
        if f.y.abs() < 1e-6 {
            f.y = 0.0;
        }
    }
}

/// Front to back, then left to right, compared at 0.1 mm so that rounding noise cannot reorder
/// places of the same row.
///
/// An insertion sort (n ≤ [`MAX_ROBOTS`], once per formation): core's `sort_unstable_by_key`
/// inlines the key into a sorting network for every comparison, some 60 KB of flash on a
/// Cortex-M4F. Places closer than 0.1 mm are refused by `validate` anyway, so ties never decide
/// an order.
fn reading_order(offsets: &mut [Vec2]) {
    let key = |f: &Vec2| {
        (
            -crate::fastmath::round(f.x * 1e4) as i64,
            -crate::fastmath::round(f.y * 1e4) as i64,
        )
    };
    for i in 1..offsets.len() {
        let mut j = i;
        while j > 0 && key(&offsets[j]) < key(&offsets[j - 1]) {
            offsets.swap(j, j - 1);
            j -= 1;
        }
    }
}

fn validate(offsets: &[Vec2]) -> Result<(), FormationError> {
    for (i, f) in offsets.iter().enumerate() {
        let index = i as u8;
        if !(f.x.is_finite() && f.y.is_finite()) {
            return Err(FormationError::NonFinite { index });
        }
        if f.x.abs() > MAX_OFFSET || f.y.abs() > MAX_OFFSET {
            return Err(FormationError::OutOfRange { index });
        }
    }
    for (i, a) in offsets.iter().enumerate() {
        for (j, b) in offsets.iter().enumerate().skip(i + 1) {
            if (a - b).norm_squared() < MIN_SEPARATION * MIN_SEPARATION {
                return Err(FormationError::Duplicate {
                    first: i as u8,
                    second: j as u8,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    const ALL: [Shape; 8] = Shape::NAMED;

    fn min_spacing(f: &Formation) -> f32 {
        let o = f.offsets();
        let mut best = f32::INFINITY;
        for i in 0..o.len() {
            for j in i + 1..o.len() {
                best = best.min((o[i] - o[j]).norm());
            }
        }
        best
    }

    #[test]
    fn every_shape_for_every_size_is_valid_centred_and_spaced() {
        for shape in ALL {
            for n in 1..=MAX_ROBOTS {
                let f = Formation::new(shape, n, 0.8).unwrap();
                assert_eq!(f.len(), n);
                let mean = f.offsets().iter().fold(Vec2::zeros(), |a, b| a + b) / n as f32;
                assert!(mean.norm() < 1e-3, "{shape:?} {n}: mean {mean:?}");
                if n > 1 {
                    // Nearest neighbours are at most one scale apart and never much closer:
                    // the scale really is the spacing.
                    let d = min_spacing(&f);
                    assert!(d <= 0.8 + 1e-4, "{shape:?} {n}: {d}");
                    assert!(d >= 0.4, "{shape:?} {n}: {d}");
                }
            }
        }
    }

    #[test]
    fn paper_rectangle_and_diamond_of_eight() {
        let s = 1.0;
        let r = Formation::new(Shape::Rectangle, 8, s).unwrap();
        // Two columns of four along the heading: x in {1.5, 0.5, -0.5, -1.5}, y = ±0.5.
        let expect = [
            (1.5, 0.5),
            (1.5, -0.5),
            (0.5, 0.5),
            (0.5, -0.5),
            (-0.5, 0.5),
            (-0.5, -0.5),
            (-1.5, 0.5),
            (-1.5, -0.5),
        ];
        for (f, e) in r.offsets().iter().zip(expect) {
            assert_abs_diff_eq!(f.x, e.0, epsilon = 1e-5);
            assert_abs_diff_eq!(f.y, e.1, epsilon = 1e-5);
        }
        let d = Formation::new(Shape::Diamond, 8, s).unwrap();
        // Corners at distance √2·s ahead, left, behind, right; side midpoints between them.
        let r2 = core::f32::consts::SQRT_2;
        let h = r2 / 2.0;
        let expect = [
            (r2, 0.0),
            (h, h),
            (h, -h),
            (0.0, r2),
            (0.0, -r2),
            (-h, h),
            (-h, -h),
            (-r2, 0.0),
        ];
        for (f, e) in d.offsets().iter().zip(expect) {
            assert_abs_diff_eq!(f.x, e.0, epsilon = 1e-5);
            assert_abs_diff_eq!(f.y, e.1, epsilon = 1e-5);
        }
    }

    #[test]
    fn four_robot_diamond_is_labelled_as_in_section_4_2() {
        let d = Formation::new(Shape::Diamond, 4, 1.0).unwrap();
        let o = d.offsets();
        // R1 front and R4 back on one diagonal (along the heading), R2 and R3 across it.
        assert!(o[0].x > 0.0 && o[0].y == 0.0);
        assert!(o[3].x < 0.0 && o[3].y == 0.0);
        assert!(o[1].x == 0.0 && o[1].y > 0.0);
        assert!(o[2].x == 0.0 && o[2].y < 0.0);
        // The performance function F of Section 4.2 is 90° in formation.
        let a = libm::atan2f(o[3].y - o[0].y, o[3].x - o[0].x);
        let b = libm::atan2f(o[2].y - o[1].y, o[2].x - o[1].x);
        let fold = |t: f32| libm::atanf(libm::tanf(t)); // arctan of the slope, as in the paper
        assert_abs_diff_eq!((fold(a) - fold(b)).abs(), PI / 2.0, epsilon = 1e-4);
    }

    #[test]
    fn small_shapes() {
        let t = Formation::new(Shape::Triangle, 3, 1.0).unwrap();
        // Equilateral, side s.
        let o = t.offsets();
        for (i, j) in [(0, 1), (1, 2), (0, 2)] {
            assert_abs_diff_eq!((o[i] - o[j]).norm(), 1.0, epsilon = 1e-5);
        }
        let c = Formation::new(Shape::Circle, 6, 1.0).unwrap();
        // Hexagon: radius = side.
        for f in c.offsets() {
            assert_abs_diff_eq!(f.norm(), 1.0, epsilon = 1e-5);
        }
        let g = Formation::new(Shape::Grid, 9, 2.0).unwrap();
        assert_abs_diff_eq!(g.offsets()[0].x, 2.0, epsilon = 1e-5);
        assert_abs_diff_eq!(g.offsets()[0].y, 2.0, epsilon = 1e-5);
        let w = Formation::new(Shape::Wedge, 5, 1.0).unwrap();
        // Apex first, in front of every other place.
        assert!(w.offsets()[1..].iter().all(|f| f.x < w.offsets()[0].x));
    }

    #[test]
    fn errors_are_typed() {
        assert_eq!(
            Formation::new(Shape::Line, 0, 1.0),
            Err(FormationError::Empty)
        );
        assert_eq!(
            Formation::new(Shape::Line, MAX_ROBOTS + 1, 1.0),
            Err(FormationError::TooMany {
                requested: MAX_ROBOTS + 1
            })
        );
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e-3, 101.0] {
            assert_eq!(
                Formation::new(Shape::Circle, 4, bad),
                Err(FormationError::BadScale)
            );
        }
        assert_eq!(
            Formation::new(Shape::Custom, 4, 1.0),
            Err(FormationError::CustomNeedsOffsets)
        );
        assert_eq!(
            Formation::custom(&[
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 0.0005)
            ]),
            Err(FormationError::Duplicate {
                first: 0,
                second: 2
            })
        );
        assert_eq!(
            Formation::custom(&[Vec2::new(f32::NAN, 0.0)]),
            Err(FormationError::NonFinite { index: 0 })
        );
        assert_eq!(
            Formation::custom(&[Vec2::new(2000.0, 0.0)]),
            Err(FormationError::OutOfRange { index: 0 })
        );
        assert_eq!(Formation::custom(&[]), Err(FormationError::Empty));
        // 64 robots in a line at 100 m would reach 3.15 km: out of the wire range.
        assert!(matches!(
            Formation::new(Shape::Line, 64, 100.0),
            Err(FormationError::OutOfRange { .. })
        ));
    }

    #[test]
    fn world_offsets_rotate_with_the_heading() {
        let f = Formation::new(Shape::Column, 3, 1.0).unwrap();
        let mut out = [Vec2::zeros(); 3];
        assert_eq!(f.world_offsets(PI / 2.0, &mut out), 3);
        // The front of a column heading north (+y) is north of the centre.
        assert_abs_diff_eq!(out[0].x, 0.0, epsilon = 1e-6);
        assert_abs_diff_eq!(out[0].y, 1.0, epsilon = 1e-6);
        let r = Rotation::new(0.7);
        let v = Vec2::new(0.3, -2.0);
        let back = r.apply_inverse(r.apply(v));
        assert_abs_diff_eq!(back.x, v.x, epsilon = 1e-6);
        assert_abs_diff_eq!(back.y, v.y, epsilon = 1e-6);
        assert_eq!(Rotation::new(f32::NAN), Rotation::IDENTITY);
    }
}
