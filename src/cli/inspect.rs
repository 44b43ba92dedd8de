//! `jamrheo inspect FILE [--format table|csv|json]`: recompute the observables of a packing file.

use super::style::{self, Format};
use anyhow::Result;
use jamrheo::io::read_packing;
use jamrheo::kernel::Interaction;
use std::path::Path;

/// Reads `file`, recomputes its observables with its own potential and prints them.
pub fn run(file: &Path, format: Format) -> Result<()> {
    let packing = read_packing(file)?;
    let observables = Interaction::new(packing.potential).observables(&packing.configuration);
    style::print(format, &observables, || super::print_observables(&observables))
}
