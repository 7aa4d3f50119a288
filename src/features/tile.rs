//! Grid tile coding (stub, being written).
/// Stub.
#[derive(Debug)]
pub struct TileCoder;
/// Stub.
#[derive(Debug)]
pub enum OffsetScheme {}
/// Stub.
#[derive(Debug)]
pub enum OutOfBounds {}
