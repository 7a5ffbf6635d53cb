//! Motion control for each body: commands that always respect the body's limits.
