//! jamrheo: rheology of jammed soft-disc packings (Bessho, Kawasaki & Miyazaki, "Pre-yielding
//! mechanical response near the jamming transition", Soft Matter 22, 2487 (2026),
//! DOI 10.1039/D5SM01183C).
//!
//! Layout, in data-flow order; imports only point down this list (a module uses its own layer
//! and the ones before it, never a later one — `.ci/layering` checks every `crate::` path):
//!
//! 1. [`kernel`] (with [`error`] and [`random`]): the pure physics — box → neighbours →
//!    interaction → FIRE / overdamped integrator;
//! 2. [`numerics`]: numbers in, numbers out — power-law fits and fit windows, Levenberg–Marquardt,
//!    the Fourier transform of a relaxation modulus, the harmonics of one period;
//! 3. [`protocol`]: one module per measurement protocol, each a resumable state machine, and the
//!    one drive loop ([`protocol::drive`]: progress, checkpoint saves, stop and abort);
//! 4. [`io`]: packing, result and checkpoint files (HDF5), records of protocol results, and the
//!    checkpoint file a drive resumes and saves ([`io::checkpoint::run_resumable`]);
//! 5. [`engine`]: campaign files, the job graph, the stores, the workers, Slurm and shards;
//! 6. [`analysis`]: aggregation over seeds, derived results, the bootstrap, figures, validation;
//! 7. the command line (`src/cli`, `src/main.rs`, in the binary).

pub mod analysis;
pub mod engine;
pub mod error;
pub mod io;
pub mod kernel;
pub mod numerics;
pub mod protocol;
pub mod random;

/// Version of the physics kernel: part of every job identity, so results from a kernel whose
/// numbers may differ are never mixed or resumed. Bump on any change to floating-point results.
pub const KERNEL_VERSION: &str = "3";
