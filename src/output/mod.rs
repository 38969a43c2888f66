//! Everything pathvel writes for people: CSV files and PNG figures in the style of the source
//! papers' plots ([`plot`]), per command ([`sim`], [`plan`], [`tune`], [`identify`]), and the
//! text tables the CLI prints ([`tables`]).

pub mod identify;
pub mod plan;
pub mod plot;
pub mod sim;
pub mod tables;
pub mod tune;

use std::path::Path;

/// Writes `text` to `path`; returns the path as text (for the `files` lists).
///
/// # Errors
/// The file and the I/O error.
pub fn write_file(path: &Path, text: &str) -> Result<String, String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path.display().to_string())
}
