//! The batch engine. At present: [`checkpoint`], the atomic HDF5 checkpoints that let every
//! protocol resume exactly (campaigns, the job graph and workers build on it).

pub mod checkpoint;
