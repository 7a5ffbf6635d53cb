//! Real-time obstacle avoidance with time-variable limit cycles (Section 2.3, eqs. 5-9).
