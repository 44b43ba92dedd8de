//! Implementations of the subcommands: each resolves its raw flags into library parameters,
//! calls the library, and prints. Errors are `anyhow` with context (the CLI edge).

pub mod aqs;
pub mod backup;
pub mod cancel;
pub mod convert;
pub mod db;
pub mod export;
pub mod find;
pub mod fit;
pub mod inspect;
pub mod manual;
pub mod minimize;
pub mod modes;
pub mod oscillatory;
pub mod plan;
pub mod plot;
pub mod prepare;
pub mod progress;
pub mod protocols;
pub mod query;
pub mod report;
pub mod resume;
pub mod retry;
pub mod run;
pub mod shard;
pub mod slurm;
pub mod status;
pub mod step;
pub mod style;
pub mod submit;
pub mod validate;
pub mod verify;
pub mod work;

/// An exit status other than 0 and 1 that a subcommand asks for (e.g. 130 after SIGINT), with
/// its one-line message: `main` prints the message and exits with the code.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct ExitWith {
    pub code: u8,
    pub message: String,
}

use jamrheo::io::checkpoint::CheckpointPolicy;
use jamrheo::kernel::Observables;
use std::path::Path;
use std::time::Duration;

/// Checkpoint policy of a standalone run writing `out`: `.{out name}.checkpoint.h5` beside
/// it, every 30 s. Rerunning the same command after an interruption resumes from it.
pub fn checkpoint_beside(out: &Path, identity: String) -> CheckpointPolicy {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    CheckpointPolicy {
        path: out.with_file_name(format!(".{name}.checkpoint.h5")),
        identity,
        interval: Duration::from_secs(30),
    }
}

/// Prints observables as an aligned table.
pub fn print_observables(o: &Observables) {
    println!("n                    {}", o.n);
    println!("phi                  {:.10}", o.phi);
    println!("box_length           {:.10}", o.box_length);
    println!("shear_strain         {:.6e}", o.shear_strain);
    println!("energy_per_particle  {:.6e}", o.energy_per_particle);
    println!("shear_stress         {:.6e}", o.shear_stress);
    println!("pressure             {:.6e}", o.pressure);
    println!("mean_force           {:.6e}", o.mean_force);
    println!("max_force            {:.6e}", o.max_force);
    println!("z                    {:.6}", o.z);
    println!("n_rattlers           {}", o.n_rattlers);
}

/// Writes `bytes` as the whole of `path`, atomically (`jamrheo::io::atomic::write`).
pub fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    jamrheo::io::atomic::write(path, bytes).map_err(anyhow::Error::msg)
}

/// A protocol's refusal of a parameter, naming the flag given for it in place of the field:
/// the flag `flags` (field → flag) names, else `--` and the field with `-` for `_`.
pub fn flag_error(mut e: jamrheo::protocol::parameters::ParameterError, flags: &[(&str, &str)]) -> anyhow::Error {
    e.field = match flags.iter().find(|(field, _)| *field == e.field) {
        Some((_, flag)) => flag.to_string(),
        None => format!("--{}", e.field.replace('_', "-")),
    };
    anyhow::Error::new(e)
}
