//! The [`Potential`] trait and potential-based reward shaping (PBRS).
//!
//! Ng, Harada & Russell (1999): for any potential `Φ: S → ℝ`, adding
//! `F(s, a, s') = γΦ(s') − Φ(s)` to the reward preserves the optimal
//! policies. A demon of the Horde uses a potential and a scale `c`:
//! `r' = r + c·(γΦ(s') − Φ(s))` (Harutyunyan et al. 2015, Eq. 7).

use crate::error::Diagnostics;
use crate::space::ObservationSpace;
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// A potential function over observations.
///
/// # Contract
///
/// - `bind` is called once, before `value`, with the environment's space; it
///   resolves dimension names to indices and reports unknown names into
///   `diag` (fields relative to the potential's own section);
/// - `value` is a pure, finite function of the observation (for finite
///   observations within the space's bounds) and never panics;
/// - the scale lives in the demon, not in the potential: implementations
///   return the unscaled `Φ` (normalised onto a documented range).
#[typetag::serde(tag = "type")]
pub trait Potential: Send + Sync + Debug + dyn_clone::DynClone {
    /// Binds to the observation space; reports problems into `diag`.
    fn bind(&mut self, space: &ObservationSpace, diag: &mut Diagnostics) {
        let _ = (space, diag);
    }

    /// `Φ(obs)`.
    fn value(&self, obs: &[f64]) -> f64;
}

dyn_clone::clone_trait_object!(Potential);

/// What `Φ` is at a terminal state.
///
/// The paper does not say. `Zero` (the default) is the choice under which
/// Ng et al.'s invariance holds for episodic tasks (Grześ 2017): the shaped
/// return of any episode that terminates then differs from the unshaped one
/// by exactly `−Φ(s₀)`, a constant, so optimal policies are unchanged.
/// `Evaluate` uses the potential's value at the terminal observation, as many
/// implementations do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerminalPotential {
    /// `Φ(terminal) = 0`.
    #[default]
    Zero,
    /// `Φ(terminal)` evaluated like any other state.
    Evaluate,
}

/// The PBRS shaping term `F = γΦ(s') − Φ(s)` (unscaled), with `Φ(s')`
/// replaced by zero when `terminal` and `mode` is [`TerminalPotential::Zero`].
/// A truncated (timed-out) transition is not terminal and uses `Φ(s')`.
#[inline]
pub fn shaping(
    gamma: f64,
    phi_s: f64,
    phi_next: f64,
    terminal: bool,
    mode: TerminalPotential,
) -> f64 {
    let next = if terminal && mode == TerminalPotential::Zero {
        0.0
    } else {
        phi_next
    };
    gamma * next - phi_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaping_is_gamma_phi_next_minus_phi() {
        assert_eq!(shaping(0.5, 2.0, 4.0, false, TerminalPotential::Zero), 0.0);
        assert_eq!(shaping(0.5, 2.0, 4.0, true, TerminalPotential::Zero), -2.0);
        assert_eq!(
            shaping(0.5, 2.0, 4.0, true, TerminalPotential::Evaluate),
            0.0
        );
    }

    /// The shaped return telescopes: Σ γᵗ F_t = γᵀ Φ(s_T) − Φ(s₀).
    #[test]
    fn shaped_return_telescopes() {
        let phis = [0.3, -1.2, 2.5, 0.7, 4.0];
        let gamma: f64 = 0.9;
        let mut sum = 0.0;
        for t in 0..phis.len() - 1 {
            sum += gamma.powi(t as i32)
                * shaping(gamma, phis[t], phis[t + 1], false, TerminalPotential::Zero);
        }
        let expected = gamma.powi(4) * phis[4] - phis[0];
        assert!((sum - expected).abs() < 1e-12);
        // with a terminal last state and Φ(terminal) = 0 it is −Φ(s₀)
        let mut sum = 0.0;
        for t in 0..phis.len() - 1 {
            let terminal = t == phis.len() - 2;
            sum += gamma.powi(t as i32)
                * shaping(
                    gamma,
                    phis[t],
                    phis[t + 1],
                    terminal,
                    TerminalPotential::Zero,
                );
        }
        assert!((sum + phis[0]).abs() < 1e-12);
    }
}
