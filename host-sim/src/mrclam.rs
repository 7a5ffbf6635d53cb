//! `host-sim mrclam <DIR>`: the localization filter replayed on the UTIAS MRCLAM dataset.

/// Arguments of `host-sim mrclam`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset directory (e.g. ../shared/data/mrclam/dataset6).
    pub dir: std::path::PathBuf,
}

/// Runs the replay and prints one JSON line.
///
/// # Errors
/// Missing or malformed dataset files.
pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("the MRCLAM replay lands with the localization issue")
}
