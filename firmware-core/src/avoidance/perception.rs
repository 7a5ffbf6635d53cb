//! Perception for independent robots (in progress).
