//! Implementations of the subcommands: each resolves its raw flags into library parameters,
//! calls the library, and prints. Errors are `anyhow` with context (the CLI edge).

pub mod cancel;
pub mod db;
pub mod inspect;
pub mod minimize;
pub mod prepare;
pub mod progress;
pub mod resume;
pub mod retry;
pub mod run;
pub mod status;
pub mod submit;
pub mod work;

use jamrheo::kernel::Observables;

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
