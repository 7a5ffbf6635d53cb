//! hetform's host simulator, as a library: the binary `host-sim` is a thin CLI over these
//! modules, and the integration tests call them directly.

pub mod bench;
pub mod corridors;
pub mod crowd;
pub mod family;
pub mod mcap_export;
pub mod mrclam;
pub mod paper;
pub mod plot;
pub mod readme;
pub mod replay;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod world;
