//! File formats: HDF5 packing files (docs/packing-format.md).
