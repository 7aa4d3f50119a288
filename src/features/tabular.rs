//! Tabular features (stub, being written).
/// Stub.
#[derive(Debug)]
pub struct Tabular;
