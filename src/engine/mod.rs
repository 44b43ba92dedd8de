//! The batch engine: checkpoints (and later campaigns, the job graph and workers).
