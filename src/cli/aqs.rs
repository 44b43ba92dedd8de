//! `jamrheo aqs PACKING --strain-max X -o FILE [--format table|csv|json]`: quasi-static shear, standalone.

use super::progress::Bar;
use super::style::{self, Format};
use anyhow::Result;
use jamrheo::io::checkpoint::run_resumable;
use jamrheo::io::records::aqs_record;
use jamrheo::io::{read_packing, write_results};
use jamrheo::protocol::aqs::{names, AqsParameters, AqsState};
use jamrheo::protocol::{identity, Parameters, StateMachine};
use std::path::Path;

/// Runs quasi-static shear on `packing` up to `gamma_max` and writes the result file.
pub fn run(packing: &Path, gamma_max: f64, out: &Path, format: Format) -> Result<()> {
    let input = read_packing(packing)?;
    let parameters = AqsParameters { gamma_max, potential: input.potential, ..AqsParameters::default() };
    parameters
        .validate()
        .map_err(|e| anyhow::anyhow!("--{}", e.to_string().replace("gamma_max", "strain-max").replace('_', "-")))?;
    let policy = super::checkpoint_beside(out, identity(AqsState::NAME, &(&parameters, &input.configuration)));
    let mut bar = Bar::new(&format!("aqs γ ≤ {gamma_max:e}"));
    let result = run_resumable(|| AqsState::new(parameters, input.configuration), &policy, &mut bar)?;
    bar.finish();
    let record = aqs_record(&result);
    write_results(out, &record)?;
    let summary = serde_json::json!({
        "strain": record.series[names::STRAIN],
        "shear_stress": record.series[names::SHEAR_STRESS],
        "g_qs": record.series[names::G_QS],
        "g_qs_linear": result.points[0].modulus,
        "drops": result.drops.len(),
    });
    style::print(format, &summary, || {
        println!(
            "G_qs(γ={:e}) = {:.6e}, {} stress drops -> {}",
            result.points[0].strain,
            result.points[0].modulus,
            result.drops.len(),
            out.display()
        );
    })
}
