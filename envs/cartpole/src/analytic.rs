//! The analytic backend: the Barto–Sutton–Anderson (1983) equations of
//! motion, integrated with explicit Euler (the default, as in BSA's and
//! Sutton's `pole.c` and gymnasium's `CartPole-v1`), semi-implicit Euler or
//! classical fourth-order Runge–Kutta.
//!
//! ## The equations
//!
//! With `M` the cart mass, `m` the pole mass, `l` the half-length, `F` the
//! force on the cart and `ξ` the angle from the upward vertical (positive
//! leaning right), frictionless (BSA's friction coefficients set to zero):
//!
//! ```text
//! temp = (F + m·l·ξ̇²·sin ξ) / (M + m)
//! ξ̈    = (g·sin ξ − cos ξ · temp) / (l · (4/3 − m·cos²ξ / (M + m)))
//! ẍ    = temp − m·l·ξ̈·cos ξ / (M + m)
//! ```
//!
//! These are the Lagrangian equations of a cart carrying a uniform rod of
//! length `2l` on an end pivot: the rod's centre `(x + l sin ξ, l cos ξ)`,
//! moment of inertia `m l²/3` about the centre give
//! `(M + m)ẍ + m l (ξ̈ cos ξ − ξ̇² sin ξ) = F` and
//! `(4/3) l ξ̈ + ẍ cos ξ = g sin ξ`, whose solution for `(ẍ, ξ̈)` is the
//! above (Florian 2007, "Correct equations for the dynamics of the
//! cart-pole system", with zero friction).
//!
//! The floating-point operations are written in gymnasium's order and
//! grouping (`gymnasium/envs/classic_control/cartpole.py`, version 1.4.0),
//! so with `integrator = "euler"` and `"semi_implicit_euler"` the trajectory
//! is the same to the bit (checked by `tests/cartpole_reference.rs`).
//!
//! ## Integrators (step `h = τ / substeps`, the force held constant)
//!
//! - `euler` (gymnasium's `"euler"`): `x ← x + h·ẋ; ẋ ← ẋ + h·ẍ;
//!   ξ ← ξ + h·ξ̇; ξ̇ ← ξ̇ + h·ξ̈`, all accelerations from the old state;
//! - `semi_implicit_euler` (gymnasium's other option): velocities first,
//!   then positions from the new velocities;
//! - `rk4`: classical Runge–Kutta on `(x, ẋ, ξ, ξ̇)`, local error `O(h⁵)`.

use crate::physics::{CartPoleModel, CartPoleState, PhysicsBackend};
use horde::prelude::Diagnostics;
use serde::{Deserialize, Serialize};

/// How the analytic backend integrates the equations of motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Explicit (forward) Euler, gymnasium's `"euler"` order (the default).
    #[default]
    Euler,
    /// Semi-implicit (symplectic) Euler: velocities, then positions.
    SemiImplicitEuler,
    /// Classical fourth-order Runge–Kutta.
    Rk4,
}

fn default_substeps() -> usize {
    1
}

/// The analytic backend, `[environment.physics] type = "analytic"`.
///
/// Config: `integrator` (`"euler"`, the default, `"semi_implicit_euler"` or
/// `"rk4"`), `substeps` (integration steps per control step, default 1, at
/// least 1). See the [module docs](self) for the equations.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Analytic {
    /// The integration method (default `euler`).
    #[serde(default)]
    pub integrator: Integrator,
    /// Integration steps per control step `τ` (default 1).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
}

impl Default for Analytic {
    fn default() -> Self {
        Self {
            integrator: Integrator::Euler,
            substeps: 1,
        }
    }
}

impl Analytic {
    /// The analytic backend with `integrator` and `substeps`.
    pub fn new(integrator: Integrator, substeps: usize) -> Self {
        Self {
            integrator,
            substeps,
        }
    }
}

/// `(ẍ, ξ̈)` in `state` under `force`, in gymnasium's operation order.
pub fn accelerations(model: &CartPoleModel, state: &CartPoleState, force: f64) -> (f64, f64) {
    let total_mass = model.pole_mass + model.cart_mass;
    let polemass_length = model.pole_mass * model.half_length;
    let costheta = state.theta.cos();
    let sintheta = state.theta.sin();
    let temp =
        (force + polemass_length * (state.theta_dot * state.theta_dot) * sintheta) / total_mass;
    let thetaacc = (model.gravity * sintheta - costheta * temp)
        / (model.half_length * (4.0 / 3.0 - model.pole_mass * (costheta * costheta) / total_mass));
    let xacc = temp - polemass_length * thetaacc * costheta / total_mass;
    (xacc, thetaacc)
}

fn derivative(model: &CartPoleModel, s: &CartPoleState, force: f64) -> CartPoleState {
    let (xacc, thetaacc) = accelerations(model, s, force);
    CartPoleState::new(s.x_dot, xacc, s.theta_dot, thetaacc)
}

fn axpy(s: &CartPoleState, h: f64, d: &CartPoleState) -> CartPoleState {
    CartPoleState::new(
        s.x + h * d.x,
        s.x_dot + h * d.x_dot,
        s.theta + h * d.theta,
        s.theta_dot + h * d.theta_dot,
    )
}

/// One integration step of length `h` with `integrator`.
pub fn integrate(
    model: &CartPoleModel,
    s: CartPoleState,
    force: f64,
    h: f64,
    integrator: Integrator,
) -> CartPoleState {
    match integrator {
        Integrator::Euler => {
            let (xacc, thetaacc) = accelerations(model, &s, force);
            CartPoleState::new(
                s.x + h * s.x_dot,
                s.x_dot + h * xacc,
                s.theta + h * s.theta_dot,
                s.theta_dot + h * thetaacc,
            )
        }
        Integrator::SemiImplicitEuler => {
            let (xacc, thetaacc) = accelerations(model, &s, force);
            let x_dot = s.x_dot + h * xacc;
            let theta_dot = s.theta_dot + h * thetaacc;
            CartPoleState::new(s.x + h * x_dot, x_dot, s.theta + h * theta_dot, theta_dot)
        }
        Integrator::Rk4 => {
            let k1 = derivative(model, &s, force);
            let k2 = derivative(model, &axpy(&s, 0.5 * h, &k1), force);
            let k3 = derivative(model, &axpy(&s, 0.5 * h, &k2), force);
            let k4 = derivative(model, &axpy(&s, h, &k3), force);
            let comb = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) / 6.0;
            let d = CartPoleState::new(
                comb(k1.x, k2.x, k3.x, k4.x),
                comb(k1.x_dot, k2.x_dot, k3.x_dot, k4.x_dot),
                comb(k1.theta, k2.theta, k3.theta, k4.theta),
                comb(k1.theta_dot, k2.theta_dot, k3.theta_dot, k4.theta_dot),
            );
            axpy(&s, h, &d)
        }
    }
}

#[typetag::serde(name = "analytic")]
impl PhysicsBackend for Analytic {
    fn validate(&self, diag: &mut Diagnostics) {
        diag.at_least("substeps", self.substeps, 1);
    }

    fn step(&mut self, model: &CartPoleModel, state: CartPoleState, force: f64) -> CartPoleState {
        let n = self.substeps.max(1);
        if n == 1 {
            return integrate(model, state, force, model.tau, self.integrator);
        }
        let h = model.tau / n as f64;
        (0..n).fold(state, |s, _| integrate(model, s, force, h, self.integrator))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bsa() -> CartPoleModel {
        CartPoleModel {
            gravity: 9.8,
            cart_mass: 1.0,
            pole_mass: 0.1,
            half_length: 0.5,
            tau: 0.02,
        }
    }

    #[test]
    fn upright_at_rest_without_force_is_an_equilibrium() {
        let s = CartPoleState::default();
        for i in [
            Integrator::Euler,
            Integrator::SemiImplicitEuler,
            Integrator::Rk4,
        ] {
            assert_eq!(integrate(&bsa(), s, 0.0, 0.02, i), s);
        }
    }

    #[test]
    fn accelerations_at_known_points() {
        // Upright, at rest, F = 10: ẍ = F/(M + m) − m l ξ̈/(M + m) with
        // ξ̈ = −(F/(M+m)) / (l (4/3 − m/(M+m))).
        let m = bsa();
        let (xacc, thetaacc) = accelerations(&m, &CartPoleState::default(), 10.0);
        let temp = 10.0 / 1.1;
        let ta = -temp / (0.5 * (4.0 / 3.0 - 0.1 / 1.1));
        assert!((thetaacc - ta).abs() < 1e-12);
        assert!((xacc - (temp - 0.05 * ta / 1.1)).abs() < 1e-12);
        // pushing right makes the pole fall left
        assert!(thetaacc < 0.0 && xacc > 0.0);
    }

    /// RK4 converges at fourth order: halving h divides the error by ~16.
    #[test]
    fn rk4_converges_at_fourth_order() {
        let m = bsa();
        let s0 = CartPoleState::new(0.1, -0.3, 0.4, 1.2);
        let run = |n: usize| {
            let mut b = Analytic::new(Integrator::Rk4, n);
            let mut s = s0;
            for _ in 0..25 {
                s = b.step(&m, s, 10.0);
            }
            s
        };
        let reference = run(256);
        let e1 = (run(4).theta - reference.theta).abs();
        let e2 = (run(8).theta - reference.theta).abs();
        let ratio = e1 / e2;
        assert!((10.0..24.0).contains(&ratio), "{e1} {e2} {ratio}");
        // and Euler at first order
        let run_e = |n: usize| {
            let mut b = Analytic::new(Integrator::Euler, n);
            let mut s = s0;
            for _ in 0..25 {
                s = b.step(&m, s, 10.0);
            }
            s
        };
        let r =
            (run_e(8).theta - reference.theta).abs() / (run_e(16).theta - reference.theta).abs();
        assert!((1.6..2.5).contains(&r), "{r}");
    }

    #[test]
    fn substeps_must_be_positive() {
        let mut diag = Diagnostics::new();
        Analytic::new(Integrator::Rk4, 0).validate(&mut diag);
        assert_eq!(diag.issues().len(), 1);
        assert_eq!(diag.issues()[0].field, "substeps");
    }
}
