//! Potentials (stub, being written).
