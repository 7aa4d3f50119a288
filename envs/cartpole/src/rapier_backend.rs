//! The rapier backend: Cart-Pole as two rigid bodies and two joints in
//! [rapier2d](https://rapier.rs) (the `f64` build, `rapier2d-f64` 0.36).
//!
//! ## The model
//!
//! - **ground**: a fixed body at the origin;
//! - **cart**: a dynamic body of mass `cart_mass` at `(x, 0)`, on a
//!   *prismatic joint* to the ground along the world `x` axis (the joint
//!   removes its vertical motion and its rotation);
//! - **pole**: a dynamic body of mass `pole_mass` whose centre of mass sits
//!   `half_length` from the pivot, with angular inertia
//!   `pole_mass · half_length² / 3` about that centre (a uniform rod of
//!   length `2 · half_length`), on a *revolute joint* whose anchor is the
//!   cart's origin and the rod's end;
//! - gravity `(0, −g)`; the control force `(F, 0)` is applied at the cart's
//!   centre of mass and held for the whole control step `τ`, which rapier
//!   integrates in `substeps` pipeline steps of `τ / substeps` (each one
//!   itself `solver_iterations` sub-steps of rapier's TGS-soft solver).
//!
//! That is the same physical system as the analytic backend's equations
//! (see [`crate::analytic`]): same masses, same inertia about the pivot
//! (`4/3 · m·l²`), no friction, no damping, no colliders (nothing collides:
//! the track sides are the environment's business). Rapier's angle is
//! counter-clockwise, so the pole's rotation is `−ξ` and its angular
//! velocity `−ξ̇`.
//!
//! The two models differ only in how they are solved: rapier integrates
//! maximal coordinates with a semi-implicit (symplectic) Euler step and
//! enforces the joints as stiff soft constraints (natural frequency `10⁶`
//! Hz), so it matches the analytic `semi_implicit_euler` integrator up to
//! the joint solver's error. `docs/cartpole.md` measures the drift.
//!
//! ## Determinism
//!
//! Rapier runs single-threaded here (the `parallel` feature is off), so a
//! trajectory is a deterministic function of the start state and the forces:
//! same inputs, same bits (`tests/cartpole_backends.rs` checks it). The world
//! is rebuilt from the state at every [`PhysicsBackend::reset`] and whenever
//! the environment hands in a state other than the one rapier last produced
//! (the soft track sides). A `clone` is exact too: rapier's world is not
//! clonable, so the copy rebuilds it from the state it was built from and
//! replays the forces applied since (a few milliseconds at most).

use crate::physics::{CartPoleModel, CartPoleState, PhysicsBackend};
use horde::prelude::Diagnostics;
use rapier2d_f64::prelude::{
    ImpulseJointSet, IntegrationParameters, MassProperties, PhysicsWorld, PrismaticJointBuilder,
    RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle, Vector,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

fn default_substeps() -> usize {
    1
}
fn default_solver_iterations() -> usize {
    4
}

/// The largest accepted `substeps` and `solver_iterations` (a typo guard).
pub const MAX_ITERATIONS: usize = 10_000;

/// The rapier2d backend, `[environment.physics] type = "rapier"`.
///
/// Config: `substeps` (rapier pipeline steps per control step `τ`;
/// default 1) and `solver_iterations` (rapier's `num_solver_iterations`,
/// its own sub-steps per pipeline step; default 4, rapier's default), both
/// in `1..=10000`. See the [module docs](self) for the model.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rapier {
    /// Pipeline steps per control step (default 1).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// rapier's `num_solver_iterations` (default 4).
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    #[serde(skip)]
    world: Option<Box<World>>,
}

impl Clone for Rapier {
    /// An independent copy in the same state, to the bit: rapier's world is
    /// not clonable, so the copy rebuilds it from the state it was built
    /// from and replays the forces applied since.
    fn clone(&self) -> Self {
        Self {
            substeps: self.substeps,
            solver_iterations: self.solver_iterations,
            world: self.world.as_ref().map(|w| Box::new(w.replayed())),
        }
    }
}

impl PartialEq for Rapier {
    /// Compares the parameters (not the cached world).
    fn eq(&self, other: &Self) -> bool {
        self.substeps == other.substeps && self.solver_iterations == other.solver_iterations
    }
}

impl Default for Rapier {
    fn default() -> Self {
        Self::new(default_substeps(), default_solver_iterations())
    }
}

impl Rapier {
    /// The rapier backend with `substeps` pipeline steps per control step and
    /// `solver_iterations` solver iterations per pipeline step.
    pub fn new(substeps: usize, solver_iterations: usize) -> Self {
        Self {
            substeps,
            solver_iterations,
            world: None,
        }
    }
}

/// The cached rapier world and the state it currently holds.
struct World {
    physics: PhysicsWorld,
    cart: RigidBodyHandle,
    pole: RigidBodyHandle,
    model: CartPoleModel,
    substeps: usize,
    solver_iterations: usize,
    /// The state rapier last produced (what the bodies hold).
    state: CartPoleState,
    /// The state the world was built from.
    origin: CartPoleState,
    /// The forces applied since it was built, for [`World::replayed`].
    forces: Vec<f64>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("model", &self.model)
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

impl World {
    fn build(
        model: &CartPoleModel,
        s: CartPoleState,
        substeps: usize,
        solver_iterations: usize,
    ) -> Self {
        let l = model.half_length;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, -model.gravity);
        physics.integration_parameters = IntegrationParameters {
            dt: model.tau / substeps as f64,
            num_solver_iterations: solver_iterations,
            ..IntegrationParameters::default()
        };
        let ground = physics.bodies.insert(RigidBodyBuilder::fixed());
        // The cart's rotational inertia does not matter (the prismatic joint
        // locks its rotation); that of a 0.5 m × 0.3 m box keeps it finite.
        let cart_inertia = model.cart_mass * (0.5f64.powi(2) + 0.3f64.powi(2)) / 12.0;
        let cart = physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(s.x, 0.0))
                .linvel(Vector::new(s.x_dot, 0.0))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    model.cart_mass,
                    cart_inertia,
                ))
                .can_sleep(false),
        );
        let (sin, cos) = (s.theta.sin(), s.theta.cos());
        let pole = physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(s.x + l * sin, l * cos))
                .rotation(-s.theta)
                .linvel(Vector::new(
                    s.x_dot + l * s.theta_dot * cos,
                    -l * s.theta_dot * sin,
                ))
                .angvel(-s.theta_dot)
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    model.pole_mass,
                    model.pole_mass * l * l / 3.0,
                ))
                .can_sleep(false),
        );
        let joints: &mut ImpulseJointSet = &mut physics.impulse_joints;
        joints.insert(
            ground,
            cart,
            PrismaticJointBuilder::new(Vector::X)
                .local_anchor1(Vector::ZERO)
                .local_anchor2(Vector::ZERO),
            true,
        );
        joints.insert(
            cart,
            pole,
            RevoluteJointBuilder::new()
                .local_anchor1(Vector::ZERO)
                .local_anchor2(Vector::new(0.0, -l)),
            true,
        );
        Self {
            physics,
            cart,
            pole,
            model: *model,
            substeps,
            solver_iterations,
            state: s,
            origin: s,
            forces: Vec::new(),
        }
    }

    /// A fresh world in the same state: rebuilt from `origin`, with the
    /// same forces applied (bodies hold more than the four state numbers,
    /// e.g. the joints' tiny violations, so rebuilding from `state` would
    /// not continue to the bit).
    fn replayed(&self) -> Self {
        let mut w = Self::build(
            &self.model,
            self.origin,
            self.substeps,
            self.solver_iterations,
        );
        for &f in &self.forces {
            w.step(f);
        }
        w
    }

    fn read(&self) -> Option<CartPoleState> {
        let cart = self.physics.bodies.get(self.cart)?;
        let pole = self.physics.bodies.get(self.pole)?;
        // rapier's angle lies in (−π, π]; unwrap it against the previous
        // state so that ξ is continuous, as in the analytic model (a pole
        // swinging through the bottom keeps counting).
        let raw = -pole.rotation().angle();
        let prev = self.state.theta;
        let theta = prev + (raw - prev + PI).rem_euclid(TAU) - PI;
        Some(CartPoleState::new(
            cart.translation().x,
            cart.linvel().x,
            theta,
            -pole.angvel(),
        ))
    }

    fn step(&mut self, force: f64) -> CartPoleState {
        self.forces.push(force);
        if let Some(cart) = self.physics.bodies.get_mut(self.cart) {
            cart.reset_forces(true);
            cart.add_force(Vector::new(force, 0.0), true);
        }
        for _ in 0..self.substeps {
            self.physics.step();
        }
        let nan = CartPoleState::new(f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        self.state = self.read().unwrap_or(nan);
        self.state
    }
}

#[typetag::serde(name = "rapier")]
impl PhysicsBackend for Rapier {
    fn validate(&self, diag: &mut Diagnostics) {
        for (field, v) in [
            ("substeps", self.substeps),
            ("solver_iterations", self.solver_iterations),
        ] {
            if !(1..=MAX_ITERATIONS).contains(&v) {
                diag.push(
                    field,
                    format!("{v} is not allowed: must be an integer in 1..={MAX_ITERATIONS}"),
                );
            }
        }
    }

    fn reset(&mut self) {
        self.world = None;
    }

    fn step(&mut self, model: &CartPoleModel, state: CartPoleState, force: f64) -> CartPoleState {
        let substeps = self.substeps.clamp(1, MAX_ITERATIONS);
        let iterations = self.solver_iterations.clamp(1, MAX_ITERATIONS);
        let reusable = self.world.as_ref().is_some_and(|w| {
            w.state.same_bits(&state)
                && w.model == *model
                && w.substeps == substeps
                && w.solver_iterations == iterations
        });
        if !reusable {
            self.world = Some(Box::new(World::build(model, state, substeps, iterations)));
        }
        match self.world.as_mut() {
            Some(w) => w.step(force),
            None => state,
        }
    }
}
