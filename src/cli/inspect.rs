//! `jamrheo inspect FILE [--json]`: recompute the observables of a packing file.

use anyhow::Result;
use jamrheo::io::read_packing;
use jamrheo::kernel::Interaction;
use std::path::Path;

/// Reads `file`, recomputes its observables with its own potential and prints them.
pub fn run(file: &Path, json: bool) -> Result<()> {
    let packing = read_packing(file)?;
    let observables = Interaction::new(packing.potential).observables(&packing.configuration);
    if json {
        println!("{}", serde_json::to_string(&observables)?);
    } else {
        super::print_observables(&observables);
    }
    Ok(())
}
