//! The position-feedback formation protocol of Section 3: shapes (Definition 3), the
//! heterogeneous operator (Definition 2), the round-robin protocol (eqs. 10-17), switching and
//! assignment.

pub mod assign;
pub mod math;
pub mod operator;
pub mod shape;

pub use assign::{AssignError, Hungarian};
pub use math::MathError;
pub use operator::{Factor, Operator, OperatorError};
pub use shape::{Formation, FormationError, Rotation};
