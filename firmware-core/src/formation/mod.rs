//! The position-feedback formation protocol of Section 3: shapes (Definition 3), the
//! heterogeneous operator (Definition 2), the round-robin protocol (eqs. 10-17), switching and
//! assignment.
