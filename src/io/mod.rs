//! File formats. This module owns everything the crate reads from or writes to disk as data:
//! the HDF5 packing file ([`packing`], specified in `docs/packing-format.md`), which stores one
//! configuration, its potential, its observables and the protocol's metadata; result files
//! of protocol runs ([`results`]) and the records that map protocol results onto them
//! ([`records`]); checkpoints of a protocol's state machine and the checkpointed driver
//! ([`checkpoint`]); and atomic replacement of files ([`atomic`]).

pub mod atomic;
pub mod checkpoint;
pub mod packing;
pub mod records;
pub mod results;

pub use packing::{
    read_packing, write_packing, PackingError, PackingErrorKind, PackingFile, ParameterValue, FORMAT_VERSION,
};
pub use results::{read_results, write_results, ResultFile, ResultFileError};
