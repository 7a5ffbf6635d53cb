//! Perception for independent robots: a laser scan into obstacles, and the narrow-passage
//! detector behind the corridor event "narrow passage ahead: switch to line" (Fig. 11 of the
//! paper).
//!
//! # Scan to obstacles ([`extract_obstacles`])
//! Beams with a return (finite, above `min_range`, below the sensor's `max_range`) become points in
//! the world. Consecutive points closer than `cluster_gap + gap_per_metre · range` form a cluster;
//! a beam without a return ends one. A cluster no wider than `max_circle_diameter` becomes a
//! circle: centred where a least-squares circle fit puts it (a laser sees only a post's near side,
//! whose mean lies in front of its centre), or on the points' mean where no plausible circle fits,
//! with the radius reaching its farthest point plus `inflate`. A wider cluster is split by iterative end-point fit (split and merge) into segments,
//! each as thick as its points' largest deviation from it plus `inflate`. Either way **every point
//! of the scan lies inside an extracted obstacle**, so the avoider's clearance to the obstacles is a
//! clearance to what the laser saw. All in static memory (one cluster's points on the stack,
//! [`MAX_SCAN_BEAMS`](crate::config::MAX_SCAN_BEAMS) at most); if the store fills, the nearest obstacles are kept.
//!
//! # Narrow passages ([`detect_narrow_passage`])
//! The free width ahead is measured in a corridor along the direction of travel, `lookahead` long
//! and 2·`min_width` to each side, cut into slices. In each slice the returns (of that slice and its
//! neighbours, so a slice is as thick as a robot) split the lateral range into free intervals.
//! An interval between two returns is free space the robot could aim for unless the laser saw a
//! surface at its middle (two returns off one wall), even where an obstacle nearer by shadows it;
//! an interval between the outermost return and the window's edge counts only if the laser saw
//! through its middle (what lies behind a wall is unknown, not free). The slice's free width is
//! its widest such interval; a slice with none (a wall across the way) is not a passage. If the
//! narrowest slice's free width is below `min_width`, that is the passage: its centre and width. A
//! gap that opens onto the window's edge is measured up to the edge, so a single wall with open
//! space beside it never reads as narrow. Give the team's direction of travel as `heading`, not the
//! heading of the moment of a robot that is swerving round something: a look-ahead that points
//! into a wall sees no way through there.

//!
//! The scan's beams and the mask that hides some of them are in `beams`, the extraction in
//! `extract`, the passage detector in `passage`.

mod beams;
mod extract;
mod passage;

pub use beams::BeamMask;
pub use extract::{ExtractParams, ExtractReport, extract_obstacles, extract_obstacles_masked};
pub use passage::{
    Passage, WayAhead, Widths, detect_narrow_passage, detect_narrow_passage_masked,
    detect_way_ahead_masked,
};

use crate::geometry::Pose;
use crate::sensors::RangeScan;
use core::fmt;

/// Why a scan could not be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerceptionError {
    /// The scan's geometry (first angle, increment, maximum range) was not finite, or the
    /// increment or range not positive.
    BadScan,
    /// The pose was not finite.
    BadPose,
    /// A parameter was not finite or not positive.
    BadParams,
}

impl fmt::Display for PerceptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PerceptionError::BadScan => "range scan geometry not finite or not positive",
            PerceptionError::BadPose => "pose not finite",
            PerceptionError::BadParams => "perception parameter not finite or not positive",
        })
    }
}

impl core::error::Error for PerceptionError {}

pub(super) fn scan_ok(scan: &RangeScan) -> bool {
    scan.angle_min.is_finite()
        && scan.angle_increment.is_finite()
        && scan.angle_increment > 0.0
        && scan.max_range.is_finite()
        && scan.max_range > 0.0
        && scan.max_range <= crate::avoidance::bounds::MAX_SIZE_M
}

pub(super) fn pose_ok(pose: &Pose) -> bool {
    pose.is_finite()
        && crate::avoidance::bounds::vec_within(
            pose.position(),
            crate::avoidance::bounds::MAX_COORD_M,
        )
}

#[cfg(test)]
mod tests;
