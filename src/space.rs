//! Observation spaces: named, bounded dimensions.
//!
//! Observations are plain `&[f64]` slices (typetag cannot serialise generic
//! traits, so nothing in the framework is generic over the observation type).
//! An [`ObservationSpace`] gives each component a name and nominal bounds;
//! tile coders use the bounds as their default range, potentials use them to
//! normalise onto `[0, 1]`, and configs refer to dimensions by name.

use serde::{Deserialize, Serialize};

/// One named, bounded component of an observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dimension {
    /// Name used in configs and CSV headers (e.g. `position`).
    pub name: String,
    /// Nominal lower bound.
    pub low: f64,
    /// Nominal upper bound.
    pub high: f64,
}

impl Dimension {
    /// A dimension named `name` over `[low, high]`.
    pub fn new(name: impl Into<String>, low: f64, high: f64) -> Self {
        Self {
            name: name.into(),
            low,
            high,
        }
    }

    /// `high - low`.
    pub fn width(&self) -> f64 {
        self.high - self.low
    }

    /// Maps `value` linearly onto `[0, 1]` (`low` → 0, `high` → 1), clamped.
    pub fn normalise(&self, value: f64) -> f64 {
        ((value - self.low) / self.width()).clamp(0.0, 1.0)
    }
}

/// The named, bounded components of an environment's observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservationSpace {
    dims: Vec<Dimension>,
}

impl ObservationSpace {
    /// A space from its dimensions, in observation order.
    pub fn new(dims: Vec<Dimension>) -> Self {
        Self { dims }
    }

    /// Number of components.
    pub fn len(&self) -> usize {
        self.dims.len()
    }

    /// True for a zero-dimensional space.
    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// The dimensions in observation order.
    pub fn dims(&self) -> &[Dimension] {
        &self.dims
    }

    /// Dimension `i`.
    pub fn dim(&self, i: usize) -> &Dimension {
        &self.dims[i]
    }

    /// Index of the dimension called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.dims.iter().position(|d| d.name == name)
    }

    /// The dimension names, comma-separated (for error messages).
    pub fn names(&self) -> String {
        self.dims
            .iter()
            .map(|d| format!("`{}`", d.name))
            .collect::<Vec<_>>()
            .join(", ")
    }
}
