//! Hashing tile coding (stub, being written).
/// Stub.
#[derive(Debug)]
pub struct HashingTileCoder;
/// Stub.
#[derive(Debug)]
pub struct IndexHashTable;
