//! Collaborative navigation (Section 2.2): a compact particle filter (eqs. 1-3), teammates as
//! moving landmarks (eq. 4), measurement models, and landmark-recognition validity q(t).
