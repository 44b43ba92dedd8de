//! Measurement protocols, one module each, driven through a checkpointable state machine.
