//! Q(lambda) (stub, being written).
/// Stub.
#[derive(Debug)]
pub struct QLambda;
/// Stub.
#[derive(Debug)]
pub enum TraceKind {}
