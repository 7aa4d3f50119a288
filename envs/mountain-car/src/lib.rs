//! Mountain Car (stub, being written).
