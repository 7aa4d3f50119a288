//! Prediction forms (stub, being written).
