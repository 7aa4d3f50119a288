//! # horde-potentials
//!
//! Shaping potentials for [`horde`]: the three Mountain Car heuristics of
//! Harutyunyan et al. (2015, Φ₁–Φ₃ of the Mountain Car section), the two
//! Cart-Pole heuristics (Φ₁, Φ₂ of its Cart-Pole section) and generic
//! combinators, all registered with typetag so a config names them with
//! `type = "..."`.
//!
//! | `type` | `Φ` | range |
//! |---|---|---|
//! | [`position`](Position) | `x̄`, the position normalised onto `[0, 1]` (paper Φ₁) | `[0, 1]` |
//! | [`height`](Height) | `h̄`, `h = sin(3x)` normalised onto `[0, 1]` (paper Φ₂) | `[0, 1]` |
//! | [`speed`](Speed) | `|v̄|²`, the squared normalised velocity (paper Φ₃) | `[0, 1]` |
//! | [`angle`](Angle) | `−|ξ̄|²`, the squared normalised pole angle (Cart-Pole Φ₁) | `[−1, 0]` |
//! | [`angular_speed`](AngularSpeed) | `−|ξ̇̄|²`, the squared normalised angular velocity (Cart-Pole Φ₂) | `[−1, 0]` |
//! | [`squared_normalised`](SquaredNormalised) | `±ȳ²` for any dimension `y` | `[0, 1]` or `[−1, 0]` |
//! | [`scaled`](Scaled) | `factor · Φ` | |
//! | [`sum`](Sum) | `Σᵢ Φᵢ` | |
//! | [`negated`](Negated) | `−Φ` | |
//! | [`constant`](Constant) | `value` | |
//!
//! "Normalised onto `[0, 1]`" uses the bounds of the environment's
//! [`ObservationSpace`], resolved once in [`Potential::bind`]; a value outside
//! the bounds is clamped (as [`Dimension::normalise`] does), so the
//! documented ranges hold for every finite observation. The scale `c` of a
//! demon lives in the demon, not in the potential.
//!
//! ```
//! use horde::prelude::*;
//! use horde_potentials as _; // link the registrations
//!
//! let space = ObservationSpace::new(vec![
//!     Dimension::new("position", -1.2, 0.6),
//!     Dimension::new("velocity", -0.07, 0.07),
//! ]);
//! let mut phi: Box<dyn Potential> = toml::from_str(r#"
//!     type = "sum"
//!     [[terms]]
//!     type = "position"
//!     [[terms]]
//!     type = "scaled"
//!     factor = 2.0
//!     potential = { type = "speed" }
//! "#).unwrap();
//! let mut diag = Diagnostics::new();
//! phi.bind(&space, &mut diag);
//! assert!(diag.is_empty());
//! // x̄ = 0.5 at x = −0.3; |v̄|² = 0.25 at v = ±0.035
//! assert!((phi.value(&[-0.3, -0.035]) - (0.5 + 2.0 * 0.25)).abs() < 1e-12);
//!
//! // unknown dimension names are reported with the allowed ones
//! let mut bad: Box<dyn Potential> = toml::from_str("type = \"height\"\ndim = \"x\"").unwrap();
//! let mut diag = Diagnostics::new();
//! diag.scoped("potentials.d2", |d| bad.bind(&space, d));
//! assert_eq!(
//!     diag.issues()[0].to_string(),
//!     "field `potentials.d2.dim`: unknown dimension `x`: the observation space has `position`, `velocity`",
//! );
//! ```
//!
//! ## Before `bind`
//!
//! Every potential resolves its dimension in `bind`; [`Potential::value`]
//! on an unbound potential (or with an observation too short for the bound
//! index) returns NaN rather than panicking, so the mistake is visible in
//! the first shaped reward.
//!
//! ## Adding a potential
//!
//! A potential over one normalised dimension is a few lines on top of
//! [`BoundDim`], which does the name lookup, the error reporting and the
//! normalisation: e.g. Cart-Pole's [`Angle`] is
//! `{ type = "squared_normalised", dim = "theta", sign = "negative" }` with
//! its own name and default `dim`.
//!
//! The registrations are linked only when this crate is: a binary that names
//! these types only in configs must still write `use horde_potentials as _;`.

#![warn(missing_docs)]

use horde::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

// ---------------------------------------------------------------------------
// Shared machinery
// ---------------------------------------------------------------------------

/// How a dimension's value is mapped onto `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// `ȳ = |y| / max(|low|, |high|)`: symmetric about zero, so `+y` and `−y`
    /// map to the same value and `y = 0` maps to `0`.
    #[default]
    Abs,
    /// `ȳ = (y − low) / (high − low)`: the linear map of the bounds onto
    /// `[0, 1]` (`low` → 0, `high` → 1).
    MinMax,
}

/// A dimension resolved against an [`ObservationSpace`]: its index and
/// bounds. The building block of the single-dimension potentials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundDim {
    /// Index of the dimension in the observation.
    pub index: usize,
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl BoundDim {
    /// Looks `name` up in `space`. Reports into `diag` under `field` (and
    /// returns `None`) an unknown name, listing the allowed ones, or
    /// non-finite or empty (`low >= high`) bounds.
    pub fn resolve(
        space: &ObservationSpace,
        name: &str,
        field: &str,
        diag: &mut Diagnostics,
    ) -> Option<Self> {
        let Some(index) = space.index_of(name) else {
            diag.push(
                field,
                format!(
                    "unknown dimension `{name}`: the observation space has {}",
                    space.names()
                ),
            );
            return None;
        };
        let d = space.dim(index);
        if !(d.low.is_finite() && d.high.is_finite() && d.low < d.high) {
            diag.push(
                field,
                format!(
                    "dimension `{name}` has bounds [{}, {}]: normalising onto [0, 1] needs finite bounds with low < high",
                    d.low, d.high
                ),
            );
            return None;
        }
        Some(Self {
            index,
            low: d.low,
            high: d.high,
        })
    }

    /// The raw component of `obs` (NaN if `obs` is too short).
    #[inline]
    pub fn get(&self, obs: &[f64]) -> f64 {
        obs.get(self.index).copied().unwrap_or(f64::NAN)
    }

    /// `(y − low)/(high − low)` clamped onto `[0, 1]`.
    #[inline]
    pub fn min_max(&self, y: f64) -> f64 {
        ((y - self.low) / (self.high - self.low)).clamp(0.0, 1.0)
    }

    /// `|y| / max(|low|, |high|)` clamped onto `[0, 1]`.
    #[inline]
    pub fn abs(&self, y: f64) -> f64 {
        (y.abs() / self.low.abs().max(self.high.abs())).clamp(0.0, 1.0)
    }

    /// `y` normalised by `how`.
    #[inline]
    pub fn normalise(&self, y: f64, how: Normalisation) -> f64 {
        match how {
            Normalisation::Abs => self.abs(y),
            Normalisation::MinMax => self.min_max(y),
        }
    }
}

fn value_of(bound: &Option<BoundDim>, obs: &[f64], f: impl FnOnce(&BoundDim, f64) -> f64) -> f64 {
    match bound {
        Some(b) => f(b, b.get(obs)),
        None => f64::NAN,
    }
}

// ---------------------------------------------------------------------------
// The paper's Mountain Car potentials
// ---------------------------------------------------------------------------

fn default_position_dim() -> String {
    "position".into()
}
fn default_velocity_dim() -> String {
    "velocity".into()
}
fn default_frequency() -> f64 {
    3.0
}

/// Φ₁ of the paper: `x̄ = (x − low)/(high − low)`, the position normalised
/// onto `[0, 1]` over the dimension's bounds ("encourage progress to the
/// right"). For Mountain Car, `x = −1.2` → 0 and `x = 0.6` → 1.
///
/// Config: `type = "position"`, `dim` (default `"position"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Position {
    /// Name of the dimension (default `position`).
    #[serde(default = "default_position_dim")]
    pub dim: String,
    #[serde(skip)]
    bound: Option<BoundDim>,
}

impl Default for Position {
    fn default() -> Self {
        Self {
            dim: default_position_dim(),
            bound: None,
        }
    }
}

#[typetag::serde(name = "position")]
impl Potential for Position {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.bound = BoundDim::resolve(space, &self.dim, "dim", diag);
    }

    fn value(&self, obs: &[f64]) -> f64 {
        value_of(&self.bound, obs, |b, x| b.min_max(x))
    }
}

/// Φ₂ of the paper: `h̄`, the height `h = sin(frequency · x)` of Mountain
/// Car's hill ("potential energy") normalised onto `[0, 1]` as
/// `(h − h_min)/(h_max − h_min)`.
///
/// `h_min` and `h_max` are the exact extremes of `sin(frequency · x)` over
/// the dimension's bounds, computed in `bind` from the endpoints and every
/// critical point `frequency · x = π/2 + kπ` inside them. For Mountain Car
/// (`[−1.2, 0.6]`, frequency 3) they are `−1` (at `x = −π/6`) and `1` (at
/// `x = π/6`), so `h̄ = (sin 3x + 1)/2`; the left hill top `x = −1.2` has
/// `h̄ ≈ 0.72` and the goal `x = 0.6` has `h̄ ≈ 0.99`. (gymnasium draws the
/// hill as `0.45 sin 3x + 0.55`, an affine map of `h` that normalises to the
/// same `h̄`.)
///
/// Config: `type = "height"`, `dim` (default `"position"`), `frequency`
/// (default `3`, finite and non-zero).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Height {
    /// Name of the position dimension (default `position`).
    #[serde(default = "default_position_dim")]
    pub dim: String,
    /// The hill is `sin(frequency · x)` (default `3`).
    #[serde(default = "default_frequency")]
    pub frequency: f64,
    #[serde(skip)]
    resolved: Option<(BoundDim, f64, f64)>,
}

impl Default for Height {
    fn default() -> Self {
        Self {
            dim: default_position_dim(),
            frequency: default_frequency(),
            resolved: None,
        }
    }
}

/// The minimum and maximum of `sin(u)` over `[a, b]` (`a <= b`, finite).
pub fn sin_extremes(a: f64, b: f64) -> (f64, f64) {
    let (sa, sb) = (a.sin(), b.sin());
    let (mut lo, mut hi) = (sa.min(sb), sa.max(sb));
    // Critical points u = π/2 + kπ; sin = +1 for even k, −1 for odd k.
    let k_first = ((a - FRAC_PI_2) / PI).ceil();
    let k_last = ((b - FRAC_PI_2) / PI).floor();
    if k_first <= k_last {
        let first_even = k_first.rem_euclid(2.0) == 0.0;
        if first_even || k_first + 1.0 <= k_last {
            hi = 1.0;
        }
        if !first_even || k_first + 1.0 <= k_last {
            lo = -1.0;
        }
    }
    (lo, hi)
}

impl Height {
    /// `(h_min, h_max)` of `sin(frequency · x)` over `[low, high]`.
    pub fn extremes(&self, low: f64, high: f64) -> (f64, f64) {
        let (a, b) = (self.frequency * low, self.frequency * high);
        sin_extremes(a.min(b), a.max(b))
    }
}

#[typetag::serde(name = "height")]
impl Potential for Height {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.resolved = None;
        let bound = BoundDim::resolve(space, &self.dim, "dim", diag);
        if !(self.frequency.is_finite() && self.frequency != 0.0) {
            diag.push(
                "frequency",
                format!(
                    "{} is not allowed: must be a finite, non-zero number",
                    self.frequency
                ),
            );
            return;
        }
        let Some(b) = bound else { return };
        let (h_min, h_max) = self.extremes(b.low, b.high);
        // sin is strictly monotone between critical points, so this only
        // fails for bounds too close together to resolve in floating point
        // (the finiteness check is a guard against NaN from sin(±inf)).
        if !(h_min.is_finite() && h_max.is_finite()) || h_max <= h_min {
            diag.push(
                "dim",
                format!(
                    "sin({} · x) is constant or not computable over the bounds [{}, {}] of `{}`: nothing to normalise",
                    self.frequency, b.low, b.high, self.dim
                ),
            );
            return;
        }
        self.resolved = Some((b, h_min, h_max));
    }

    fn value(&self, obs: &[f64]) -> f64 {
        match &self.resolved {
            Some((b, h_min, h_max)) => {
                let h = (self.frequency * b.get(obs)).sin();
                ((h - h_min) / (h_max - h_min)).clamp(0.0, 1.0)
            }
            None => f64::NAN,
        }
    }
}

/// Φ₃ of the paper: `|v̄|²`, the squared normalised velocity ("kinetic
/// energy").
///
/// The paper writes `|v̄|²` with `v̄` "the normalisation onto `[0, 1]`",
/// which is ambiguous for a velocity whose range is symmetric about zero:
///
/// - `normalisation = "abs"` (the default): `v̄ = |v| / max(|low|, |high|)`.
///   Standing still has potential 0 and `±v` have equal potential, so Φ₃ is
///   the kinetic energy `v²` up to a constant factor, which is what the
///   paper's wording ("encourage higher speeds (kinetic energy)") and the
///   absolute value in `|v̄|²` describe.
/// - `normalisation = "min_max"`: `v̄ = (v − low)/(high − low)`, then squared:
///   the literal linear map of `[−0.07, 0.07]` onto `[0, 1]`. It is *not*
///   symmetric (full reverse speed has Φ = 0, standing still 0.25, full
///   forward speed 1), so it rewards moving right rather than moving fast;
///   kept as one config line for whoever reads the paper that way.
///
/// Config: `type = "speed"`, `dim` (default `"velocity"`), `normalisation`
/// (`"abs"` or `"min_max"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Speed {
    /// Name of the velocity dimension (default `velocity`).
    #[serde(default = "default_velocity_dim")]
    pub dim: String,
    /// How `v` is normalised before squaring (default `abs`).
    #[serde(default)]
    pub normalisation: Normalisation,
    #[serde(skip)]
    bound: Option<BoundDim>,
}

impl Default for Speed {
    fn default() -> Self {
        Self {
            dim: default_velocity_dim(),
            normalisation: Normalisation::Abs,
            bound: None,
        }
    }
}

#[typetag::serde(name = "speed")]
impl Potential for Speed {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.bound = BoundDim::resolve(space, &self.dim, "dim", diag);
    }

    fn value(&self, obs: &[f64]) -> f64 {
        let how = self.normalisation;
        value_of(&self.bound, obs, |b, v| b.normalise(v, how).powi(2))
    }
}

/// The sign of a [`SquaredNormalised`] potential.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sign {
    /// `Φ = +ȳ²` ∈ `[0, 1]`.
    #[default]
    Positive,
    /// `Φ = −ȳ²` ∈ `[−1, 0]` (e.g. Cart-Pole: penalise the pole's angle).
    Negative,
}

/// `Φ = ±ȳ²` for any dimension `y`, normalised as in [`Speed`]: the general
/// form of Φ₃. Cart-Pole's angle potential `−(normalised |ξ|)²` is
/// `{ type = "squared_normalised", dim = "angle", sign = "negative" }`.
///
/// Config: `type = "squared_normalised"`, `dim` (required), `normalisation`
/// (default `"abs"`), `sign` (`"positive"`, the default, or `"negative"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SquaredNormalised {
    /// Name of the dimension.
    pub dim: String,
    /// How `y` is normalised before squaring (default `abs`).
    #[serde(default)]
    pub normalisation: Normalisation,
    /// Sign of the result (default positive).
    #[serde(default)]
    pub sign: Sign,
    #[serde(skip)]
    bound: Option<BoundDim>,
}

impl SquaredNormalised {
    /// `±ȳ²` over the dimension called `dim`.
    pub fn new(dim: impl Into<String>, normalisation: Normalisation, sign: Sign) -> Self {
        Self {
            dim: dim.into(),
            normalisation,
            sign,
            bound: None,
        }
    }
}

#[typetag::serde(name = "squared_normalised")]
impl Potential for SquaredNormalised {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.bound = BoundDim::resolve(space, &self.dim, "dim", diag);
    }

    fn value(&self, obs: &[f64]) -> f64 {
        let (how, sign) = (self.normalisation, self.sign);
        value_of(&self.bound, obs, |b, y| {
            let sq = b.normalise(y, how).powi(2);
            match sign {
                Sign::Positive => sq,
                Sign::Negative => -sq,
            }
        })
    }
}

// ---------------------------------------------------------------------------
// The paper's Cart-Pole potentials
// ---------------------------------------------------------------------------

fn default_angle_dim() -> String {
    "theta".into()
}
fn default_angular_velocity_dim() -> String {
    "theta_dot".into()
}

fn negative_square_abs(bound: &Option<BoundDim>, obs: &[f64]) -> f64 {
    value_of(bound, obs, |b, y| -b.abs(y).powi(2))
}

/// Cart-Pole Φ₁ of the paper: `Φ = −|ξ̄|²` with `|ξ̄| = |ξ| / max(|low|,
/// |high|)` over the angle dimension's bounds ("discourage angles far from
/// the equilibrium"). With `horde-cartpole`'s bounds `[−π/4, π/4]` (the
/// failure angle) that is `|ξ̄| = |ξ| / (π/4)`: upright is 0, a pole about to
/// drop is −1, and angles beyond the bounds are clamped to −1.
///
/// Identical to `{ type = "squared_normalised", dim = "theta", sign =
/// "negative" }` ([`SquaredNormalised`]). Config: `type = "angle"`, `dim`
/// (default `"theta"`, the name `horde-cartpole` gives the angle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Angle {
    /// Name of the angle dimension (default `theta`).
    #[serde(default = "default_angle_dim")]
    pub dim: String,
    #[serde(skip)]
    bound: Option<BoundDim>,
}

impl Default for Angle {
    fn default() -> Self {
        Self {
            dim: default_angle_dim(),
            bound: None,
        }
    }
}

#[typetag::serde(name = "angle")]
impl Potential for Angle {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.bound = BoundDim::resolve(space, &self.dim, "dim", diag);
    }

    fn value(&self, obs: &[f64]) -> f64 {
        negative_square_abs(&self.bound, obs)
    }
}

/// Cart-Pole Φ₂ of the paper: `Φ = −|ξ̇̄|²` with `|ξ̇̄| = |ξ̇| / max(|low|,
/// |high|)` over the angular-velocity dimension's bounds ("discourage high
/// speeds, which are likelier to result in dropping the pole"). With
/// `horde-cartpole`'s default bounds `[−3, 3]` rad/s that is
/// `|ξ̇̄| = |ξ̇| / 3`, clamped to 1 beyond the bound (the env's
/// `angular_velocity_bound` sets it).
///
/// Identical to `{ type = "squared_normalised", dim = "theta_dot", sign =
/// "negative" }`. Config: `type = "angular_speed"`, `dim` (default
/// `"theta_dot"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngularSpeed {
    /// Name of the angular-velocity dimension (default `theta_dot`).
    #[serde(default = "default_angular_velocity_dim")]
    pub dim: String,
    #[serde(skip)]
    bound: Option<BoundDim>,
}

impl Default for AngularSpeed {
    fn default() -> Self {
        Self {
            dim: default_angular_velocity_dim(),
            bound: None,
        }
    }
}

#[typetag::serde(name = "angular_speed")]
impl Potential for AngularSpeed {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        self.bound = BoundDim::resolve(space, &self.dim, "dim", diag);
    }

    fn value(&self, obs: &[f64]) -> f64 {
        negative_square_abs(&self.bound, obs)
    }
}

// ---------------------------------------------------------------------------
// Combinators
// ---------------------------------------------------------------------------

/// `Φ = factor · inner`. Config: `type = "scaled"`, `factor` (finite),
/// `potential` (a table naming the inner potential).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scaled {
    /// The multiplier.
    pub factor: f64,
    /// The inner potential.
    pub potential: Box<dyn Potential>,
}

#[typetag::serde(name = "scaled")]
impl Potential for Scaled {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        diag.finite("factor", self.factor);
        diag.scoped("potential", |d| self.potential.bind(space, d));
    }

    fn value(&self, obs: &[f64]) -> f64 {
        self.factor * self.potential.value(obs)
    }
}

/// `Φ = Σᵢ termsᵢ`, summed in order. Config: `type = "sum"`, `terms` (an
/// array of at least one potential, e.g. `[[terms]]` tables).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sum {
    /// The summands.
    pub terms: Vec<Box<dyn Potential>>,
}

#[typetag::serde(name = "sum")]
impl Potential for Sum {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        if self.terms.is_empty() {
            diag.push(
                "terms",
                "is empty: a sum needs at least one term (use `constant` for a fixed value)",
            );
        }
        for (i, t) in self.terms.iter_mut().enumerate() {
            diag.scoped(&format!("terms[{i}]"), |d| t.bind(space, d));
        }
    }

    fn value(&self, obs: &[f64]) -> f64 {
        self.terms.iter().map(|t| t.value(obs)).sum()
    }
}

/// `Φ = −inner`. Config: `type = "negated"`, `potential`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Negated {
    /// The inner potential.
    pub potential: Box<dyn Potential>,
}

#[typetag::serde(name = "negated")]
impl Potential for Negated {
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        diag.scoped("potential", |d| self.potential.bind(space, d));
    }

    fn value(&self, obs: &[f64]) -> f64 {
        -self.potential.value(obs)
    }
}

/// `Φ = value` everywhere. A constant potential shapes nothing except at
/// terminal states (`F = γc − c` elsewhere): useful as a control. Config:
/// `type = "constant"`, `value` (finite).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Constant {
    /// The value.
    pub value: f64,
}

#[typetag::serde(name = "constant")]
impl Potential for Constant {
    fn bind(&mut self, _space: &ObservationSpace, diag: &mut Diagnostics) {
        diag.finite("value", self.value);
    }

    fn value(&self, _obs: &[f64]) -> f64 {
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_6;

    fn mc_space() -> ObservationSpace {
        ObservationSpace::new(vec![
            Dimension::new("position", -1.2, 0.6),
            Dimension::new("velocity", -0.07, 0.07),
        ])
    }

    fn parse(s: &str) -> Box<dyn Potential> {
        toml::from_str(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    fn bound(s: &str) -> Box<dyn Potential> {
        let mut p = parse(s);
        let mut diag = Diagnostics::new();
        p.bind(&mc_space(), &mut diag);
        assert!(diag.is_empty(), "{:?}", diag.issues());
        p
    }

    fn bind_issues(s: &str, space: &ObservationSpace) -> Vec<String> {
        let mut p = parse(s);
        let mut diag = Diagnostics::new();
        diag.scoped("potentials.p", |d| p.bind(space, d));
        diag.issues().iter().map(|i| i.to_string()).collect()
    }

    fn grid() -> impl Iterator<Item = [f64; 2]> {
        (0..=180).flat_map(|i| {
            (0..=140).map(move |j| {
                [
                    -1.2 + 1.8 * i as f64 / 180.0,
                    -0.07 + 0.14 * j as f64 / 140.0,
                ]
            })
        })
    }

    #[test]
    fn position_known_points() {
        let p = bound("type = \"position\"");
        assert_eq!(p.value(&[-1.2, 0.0]), 0.0);
        assert_eq!(p.value(&[0.6, 0.0]), 1.0);
        assert!((p.value(&[-0.3, 0.05]) - 0.5).abs() < 1e-15);
        assert!((p.value(&[-0.5, 0.0]) - 0.7 / 1.8).abs() < 1e-15);
    }

    #[test]
    fn height_known_points() {
        let p = bound("type = \"height\"");
        assert!((p.value(&[FRAC_PI_6, 0.0]) - 1.0).abs() < 1e-15);
        assert!(p.value(&[-FRAC_PI_6, 0.0]).abs() < 1e-15);
        assert!((p.value(&[-1.2, 0.0]) - ((-3.6f64).sin() + 1.0) / 2.0).abs() < 1e-15);
        assert!((p.value(&[0.6, 0.0]) - (1.8f64.sin() + 1.0) / 2.0).abs() < 1e-15);
        // the maximum over a fine grid is at π/6
        let best = (0..=18000)
            .map(|i| -1.2 + 1.8 * i as f64 / 18000.0)
            .max_by(|a, b| p.value(&[*a, 0.0]).total_cmp(&p.value(&[*b, 0.0])))
            .unwrap();
        assert!((best - FRAC_PI_6).abs() < 1e-3, "{best}");
    }

    #[test]
    fn sin_extremes_for_general_bounds() {
        // no critical point inside: the endpoints
        let (lo, hi) = sin_extremes(0.1, 1.0);
        assert_eq!((lo, hi), (0.1f64.sin(), 1.0f64.sin()));
        // only a maximum inside
        let (lo, hi) = sin_extremes(0.5, 2.0);
        assert_eq!((lo, hi), (0.5f64.sin(), 1.0));
        // only a minimum inside (u = −π/2)
        let (lo, hi) = sin_extremes(-2.0, -1.0);
        assert_eq!((lo, hi), (-1.0, (-1.0f64).sin()));
        // Mountain Car
        assert_eq!(sin_extremes(-3.6, 1.8), (-1.0, 1.0));
        // a wide range, and one far from zero with one odd critical point
        assert_eq!(sin_extremes(-100.0, 100.0), (-1.0, 1.0));
        let k = 41.0;
        let u = FRAC_PI_2 + k * PI;
        let (lo, hi) = sin_extremes(u - 0.2, u + 0.1);
        assert_eq!(lo, -1.0);
        assert_eq!(hi, (u - 0.2).sin().max((u + 0.1).sin()));
        // agrees with brute force on random-ish intervals
        for i in 0..200 {
            let a = -7.0 + 0.07 * i as f64;
            let b = a + 0.013 * (i % 37) as f64 + 1e-3;
            let (lo, hi) = sin_extremes(a, b);
            let n = 20000;
            let (mut blo, mut bhi) = (f64::INFINITY, f64::NEG_INFINITY);
            for j in 0..=n {
                let s = (a + (b - a) * j as f64 / n as f64).sin();
                blo = blo.min(s);
                bhi = bhi.max(s);
            }
            assert!(
                lo <= blo + 1e-15 && (lo - blo).abs() < 1e-6,
                "[{a}, {b}]: {lo} vs {blo}"
            );
            assert!(
                hi >= bhi - 1e-15 && (hi - bhi).abs() < 1e-6,
                "[{a}, {b}]: {hi} vs {bhi}"
            );
        }
    }

    #[test]
    fn height_normalises_over_general_bounds() {
        // [0, 0.4], freq 3: u ∈ [0, 1.2], sin increasing: h̄(0) = 0, h̄(0.4) = 1
        let space = ObservationSpace::new(vec![Dimension::new("position", 0.0, 0.4)]);
        let mut p = parse("type = \"height\"");
        let mut diag = Diagnostics::new();
        p.bind(&space, &mut diag);
        assert!(diag.is_empty());
        assert_eq!(p.value(&[0.0]), 0.0);
        assert_eq!(p.value(&[0.4]), 1.0);
        // negative frequency mirrors the hill
        let mut p = parse("type = \"height\"\nfrequency = -3.0");
        p.bind(&mc_space(), &mut diag);
        assert!(diag.is_empty());
        assert!((p.value(&[-FRAC_PI_6, 0.0]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn speed_is_symmetric_and_min_max_is_not() {
        let p = bound("type = \"speed\"");
        assert_eq!(p.value(&[-0.5, 0.0]), 0.0);
        assert_eq!(p.value(&[-0.5, 0.07]), 1.0);
        assert_eq!(p.value(&[-0.5, -0.07]), 1.0);
        for v in [0.01, 0.0234, 0.05, 0.069] {
            assert_eq!(p.value(&[0.0, v]), p.value(&[0.0, -v]));
            assert!((p.value(&[0.0, v]) - (v / 0.07).powi(2)).abs() < 1e-15);
        }
        let q = bound("type = \"speed\"\nnormalisation = \"min_max\"");
        assert_eq!(q.value(&[0.0, -0.07]), 0.0);
        assert!((q.value(&[0.0, 0.0]) - 0.25).abs() < 1e-15);
        assert_eq!(q.value(&[0.0, 0.07]), 1.0);
    }

    #[test]
    fn squared_normalised_covers_cart_pole_shape() {
        let space = ObservationSpace::new(vec![
            Dimension::new("x", -4.0, 4.0),
            Dimension::new("angle", -0.25 * PI, 0.25 * PI),
        ]);
        let mut p = parse("type = \"squared_normalised\"\ndim = \"angle\"\nsign = \"negative\"");
        let mut diag = Diagnostics::new();
        p.bind(&space, &mut diag);
        assert!(diag.is_empty());
        assert_eq!(p.value(&[1.0, 0.0]), 0.0);
        assert!((p.value(&[1.0, -0.125 * PI]) + 0.25).abs() < 1e-15);
        assert_eq!(p.value(&[1.0, 0.25 * PI]), -1.0);
        // equals `speed` on the velocity dimension
        let a = bound("type = \"squared_normalised\"\ndim = \"velocity\"");
        let b = bound("type = \"speed\"");
        for o in grid() {
            assert_eq!(a.value(&o), b.value(&o));
        }
    }

    fn cp_space() -> ObservationSpace {
        ObservationSpace::new(vec![
            Dimension::new("x", -4.0, 4.0),
            Dimension::new("x_dot", -3.0, 3.0),
            Dimension::new("theta", -0.25 * PI, 0.25 * PI),
            Dimension::new("theta_dot", -3.0, 3.0),
        ])
    }

    fn cp_bound(s: &str) -> Box<dyn Potential> {
        let mut p = parse(s);
        let mut diag = Diagnostics::new();
        p.bind(&cp_space(), &mut diag);
        assert!(diag.is_empty(), "{:?}", diag.issues());
        p
    }

    #[test]
    fn cart_pole_potentials_known_points_and_equivalence() {
        let angle = cp_bound("type = \"angle\"");
        let speed = cp_bound("type = \"angular_speed\"");
        assert_eq!(angle.value(&[1.0, 2.0, 0.0, 2.5]), 0.0);
        assert!((angle.value(&[1.0, 2.0, -0.125 * PI, 2.5]) + 0.25).abs() < 1e-15);
        assert_eq!(angle.value(&[0.0, 0.0, 0.25 * PI, 0.0]), -1.0);
        assert_eq!(angle.value(&[0.0, 0.0, -2.0, 0.0]), -1.0); // clamped
        assert_eq!(speed.value(&[0.0, 0.0, 0.3, 0.0]), 0.0);
        assert!((speed.value(&[0.0, 0.0, 0.3, -1.5]) + 0.25).abs() < 1e-15);
        assert_eq!(speed.value(&[0.0, 0.0, 0.3, 7.0]), -1.0);
        let sq_angle =
            cp_bound("type = \"squared_normalised\"\ndim = \"theta\"\nsign = \"negative\"");
        let sq_speed =
            cp_bound("type = \"squared_normalised\"\ndim = \"theta_dot\"\nsign = \"negative\"");
        for i in 0..=40 {
            for j in 0..=40 {
                let o = [0.3, -1.0, -1.0 + 0.05 * i as f64, -4.0 + 0.2 * j as f64];
                assert_eq!(angle.value(&o), sq_angle.value(&o));
                assert_eq!(speed.value(&o), sq_speed.value(&o));
                assert!((-1.0..=0.0).contains(&angle.value(&o)));
                assert!((-1.0..=0.0).contains(&speed.value(&o)));
            }
        }
        // round trip, defaults written out, unknown dims and fields rejected
        let text = toml::to_string(&angle).unwrap();
        assert!(text.contains("dim = \"theta\""), "{text}");
        assert_eq!(toml::to_string(&parse(&text)).unwrap(), text);
        let got = bind_issues("type = \"angular_speed\"\ndim = \"omega\"", &cp_space());
        assert_eq!(
            got,
            ["field `potentials.p.dim`: unknown dimension `omega`: the observation space has `x`, `x_dot`, `theta`, `theta_dot`"]
        );
        assert!(
            toml::from_str::<Box<dyn Potential>>("type = \"angle\"\nsign = \"negative\"").is_err()
        );
    }

    #[test]
    fn all_paper_potentials_lie_in_unit_interval() {
        for s in [
            "type = \"position\"",
            "type = \"height\"",
            "type = \"speed\"",
            "type = \"speed\"\nnormalisation = \"min_max\"",
        ] {
            let p = bound(s);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for o in grid() {
                let v = p.value(&o);
                assert!((0.0..=1.0).contains(&v), "{s} at {o:?}: {v}");
                lo = lo.min(v);
                hi = hi.max(v);
            }
            // the range is used: close to 0 and to 1 somewhere on the grid
            assert!(lo < 1e-3 && hi > 1.0 - 1e-3, "{s}: [{lo}, {hi}]");
            // clamped outside the bounds
            for o in [[-5.0, 1.0], [5.0, -1.0]] {
                let v = p.value(&o);
                assert!((0.0..=1.0).contains(&v), "{s} at {o:?}: {v}");
            }
        }
    }

    #[test]
    fn combinators() {
        let x = [-0.3, -0.035];
        let pos = 0.5;
        let spd = 0.25;
        let p = bound("type = \"scaled\"\nfactor = -2.0\npotential = { type = \"position\" }");
        assert!((p.value(&x) + 2.0 * pos).abs() < 1e-15);
        let p = bound("type = \"negated\"\n[potential]\ntype = \"speed\"");
        assert!((p.value(&x) + spd).abs() < 1e-15);
        let p = bound("type = \"constant\"\nvalue = 4.5");
        assert_eq!(p.value(&x), 4.5);
        let p = bound(
            "type = \"sum\"\nterms = [{ type = \"position\" }, { type = \"speed\" }, { type = \"constant\", value = 1.0 }]",
        );
        assert!((p.value(&x) - (pos + spd + 1.0)).abs() < 1e-15);
    }

    #[test]
    fn unbound_or_short_observation_gives_nan() {
        let p = parse("type = \"position\"");
        assert!(p.value(&[0.0, 0.0]).is_nan());
        let p = bound("type = \"speed\"");
        assert!(p.value(&[0.0]).is_nan());
    }

    #[test]
    fn bind_errors() {
        let space = mc_space();
        let got = bind_issues("type = \"position\"\ndim = \"pos\"", &space);
        assert_eq!(
            got,
            ["field `potentials.p.dim`: unknown dimension `pos`: the observation space has `position`, `velocity`"]
        );
        // every problem of a nested config, with paths
        let got = bind_issues(
            r#"
            type = "sum"
            [[terms]]
            type = "speed"
            dim = "v"
            [[terms]]
            type = "scaled"
            factor = nan
            potential = { type = "height", frequency = 0.0 }
            [[terms]]
            type = "negated"
            potential = { type = "constant", value = inf }
            "#,
            &space,
        );
        let fields: Vec<&str> = got.iter().map(|s| s.split('`').nth(1).unwrap()).collect();
        assert_eq!(
            fields,
            [
                "potentials.p.terms[0].dim",
                "potentials.p.terms[1].factor",
                "potentials.p.terms[1].potential.frequency",
                "potentials.p.terms[2].potential.value"
            ],
            "{got:#?}"
        );
        assert_eq!(bind_issues("type = \"sum\"\nterms = []", &space).len(), 1);
        // degenerate and non-finite bounds
        let bad = ObservationSpace::new(vec![
            Dimension::new("position", 0.5, 0.5),
            Dimension::new("velocity", f64::NEG_INFINITY, 1.0),
        ]);
        for s in [
            "type = \"position\"",
            "type = \"height\"",
            "type = \"speed\"",
        ] {
            let got = bind_issues(s, &bad);
            assert_eq!(got.len(), 1, "{s}: {got:?}");
            assert!(
                got[0].contains("potentials.p.dim") && got[0].contains("low < high"),
                "{got:?}"
            );
        }
    }

    #[test]
    fn unknown_fields_are_rejected() {
        for s in [
            "type = \"position\"\ndimension = \"position\"",
            "type = \"speed\"\nnormalization = \"abs\"",
            "type = \"height\"\nfreq = 3.0",
            "type = \"constant\"\nvalue = 1.0\nscale = 2.0",
        ] {
            assert!(toml::from_str::<Box<dyn Potential>>(s).is_err(), "{s}");
        }
        let err =
            toml::from_str::<Box<dyn Potential>>("type = \"speed\"\nnormalisation = \"minmax\"")
                .unwrap_err()
                .to_string();
        assert!(err.contains("abs") && err.contains("min_max"), "{err}");
    }

    #[test]
    fn toml_round_trips() {
        let sources = [
            "type = \"position\"",
            "type = \"height\"\nfrequency = 2.5",
            "type = \"speed\"\nnormalisation = \"min_max\"",
            "type = \"squared_normalised\"\ndim = \"velocity\"\nsign = \"negative\"",
            "type = \"constant\"\nvalue = -0.5",
            "type = \"scaled\"\nfactor = 3.0\n[potential]\ntype = \"negated\"\n[potential.potential]\ntype = \"height\"",
            "type = \"sum\"\n[[terms]]\ntype = \"position\"\n[[terms]]\ntype = \"scaled\"\nfactor = 0.5\npotential = { type = \"speed\" }",
        ];
        let probe = [[-1.1, 0.06], [-0.5, 0.0], [0.2, -0.03], [0.59, 0.069]];
        for s in sources {
            let p = bound(s);
            let text = toml::to_string(&p).unwrap();
            let mut q = parse(&text);
            assert_eq!(toml::to_string(&q).unwrap(), text, "{s}");
            let mut diag = Diagnostics::new();
            q.bind(&mc_space(), &mut diag);
            assert!(diag.is_empty());
            for o in probe {
                assert_eq!(p.value(&o), q.value(&o), "{s} at {o:?}");
            }
            // the bound state is not serialised
            assert!(
                !text.contains("bound") && !text.contains("resolved"),
                "{text}"
            );
        }
        // defaults are written out explicitly
        let text = toml::to_string(&parse("type = \"speed\"")).unwrap();
        assert!(
            text.contains("dim = \"velocity\"") && text.contains("normalisation = \"abs\""),
            "{text}"
        );
    }
}
