//! File formats. This module owns everything the crate reads from or writes to disk as data:
//! at present the HDF5 packing file ([`packing`], specified in `docs/packing-format.md`), which
//! stores one configuration, its potential, its observables and the protocol's metadata.

pub mod packing;

pub use packing::{
    read_packing, write_packing, PackingError, PackingFile, ParameterValue, FORMAT_VERSION,
};
