//! GQ(λ) (stub, being written).
/// Stub.
#[derive(Debug)]
pub struct GqLambda;
