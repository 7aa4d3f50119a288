//! The [`FeatureMap`] trait and the tile coders.
//!
//! A feature map turns an observation into a fixed number of *active* binary
//! features (sparse indices into `0..num_features()`). Learners keep one
//! weight block per action: the state-action feature of `(s, a)` for active
//! state feature `i` is `a * num_features() + i`.

mod hashing;
mod tabular;
mod tile;

pub use hashing::{HashingTileCoder, IndexHashTable};
pub use tabular::Tabular;
pub use tile::{OffsetScheme, OutOfBounds, TileCoder};

use crate::error::{Diagnostics, FeatureError};
use crate::space::ObservationSpace;
use std::fmt::Debug;

/// Maps observations to sparse binary features.
///
/// # Contract
///
/// - `bind` is called once, before any other method, with the environment's
///   observation space; it resolves defaults (e.g. bounds) and reports every
///   mismatch into `diag` (fields relative to the `features` section).
/// - after `bind`, `num_features()` and `num_active()` are constant;
/// - `active` writes exactly `num_active()` indices, each `< num_features()`,
///   into `out` (whose length is `num_active()`), in a fixed order (tiling
///   order for tile coders), or returns an error for a non-finite input; it
///   never panics.
#[typetag::serde(tag = "type")]
pub trait FeatureMap: Send + Sync + Debug + dyn_clone::DynClone {
    /// Binds the map to an observation space; reports problems into `diag`.
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics);

    /// Number of distinct state features (the size of one action's block).
    fn num_features(&self) -> usize;

    /// Number of features active for every observation.
    fn num_active(&self) -> usize;

    /// Writes the active feature indices of `obs` into `out`.
    fn active(&mut self, obs: &[f64], out: &mut [usize]) -> Result<(), FeatureError>;
}

dyn_clone::clone_trait_object!(FeatureMap);
