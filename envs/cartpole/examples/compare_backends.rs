//! Measures how far rapier drifts from the analytic model.
//!
//! ```sh
//! cargo run --release -p horde-cartpole --example compare_backends
//! ```
//!
//! From the same start, both backends receive the same action sequence
//! (a seeded random sequence, and a balancing controller's), with the soft
//! track sides and failure disabled (a wide `angle_limit`), and the largest
//! absolute difference of each state component over the horizon is printed,
//! against the analytic `rk4` reference with 64 substeps (essentially the
//! exact ODE solution) and against analytic `semi_implicit_euler` (rapier's
//! own integration scheme).

use horde::prelude::*;
use horde::rand::RngExt;
use horde_cartpole::{Analytic, CartPole, CartPoleState, Integrator, Rapier};

fn run(env: &mut CartPole, start: CartPoleState, actions: &[usize]) -> Vec<CartPoleState> {
    let mut rng = horde::rng::run_rng(0, 0, horde::rng::Stream::Environment);
    let mut obs = [0.0; 4];
    env.start_state = start.to_array();
    env.reset(&mut rng, &mut obs);
    let mut out = Vec::with_capacity(actions.len());
    for &a in actions {
        if env.step(a, &mut rng, &mut obs).is_err() {
            break;
        }
        out.push(env.state());
    }
    out
}

fn max_diff(a: &[CartPoleState], b: &[CartPoleState], horizon: usize) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for (p, q) in a.iter().zip(b).take(horizon) {
        for (i, (u, v)) in p.to_array().iter().zip(q.to_array()).enumerate() {
            m[i] = m[i].max((u - v).abs());
        }
    }
    m
}

fn main() {
    let mut base = CartPole::default();
    base.angle_limit = std::f64::consts::FRAC_PI_2;
    base.track_limit = 1e6;
    let with = |physics: Box<dyn horde_cartpole::PhysicsBackend>| {
        let mut env = base.clone();
        env.physics = physics;
        env
    };
    let mut rng = horde::rng::run_rng(7, 0, horde::rng::Stream::Behaviour);
    let random: Vec<usize> = (0..1000).map(|_| rng.random_range(0..2usize)).collect();
    let start = CartPoleState::new(0.0, 0.0, 0.05, 0.0);
    let mut exact = with(Box::new(Analytic::new(Integrator::Rk4, 64)));
    let mut sie = with(Box::new(Analytic::new(Integrator::SemiImplicitEuler, 1)));
    let mut euler = base.clone();
    println!("backend                              horizon  max|dx|     max|dx_dot|  max|dtheta|  max|dtheta_dot|   (vs rk4x64 | vs semi-implicit Euler)");
    // a short random sequence before the pole falls past pi/2
    let ref_exact = run(&mut exact, start, &random);
    let ref_sie = run(&mut sie, start, &random);
    let horizon = ref_exact
        .iter()
        .position(|s| s.theta.abs() > 1.2)
        .unwrap_or(ref_exact.len());
    let e = run(&mut euler, start, &random);
    println!(
        "analytic euler                      {horizon:5}  {:?}",
        max_diff(&e, &ref_exact, horizon)
    );
    println!(
        "analytic semi_implicit_euler        {horizon:5}  {:?}",
        max_diff(&ref_sie, &ref_exact, horizon)
    );
    for (substeps, iters) in [(1, 4), (1, 1), (1, 8), (2, 4), (4, 4), (10, 4)] {
        let mut r = with(Box::new(Rapier::new(substeps, iters)));
        let t = run(&mut r, start, &random);
        let mut same_h = with(Box::new(Analytic::new(
            Integrator::SemiImplicitEuler,
            substeps * iters,
        )));
        let sie_h = run(&mut same_h, start, &random);
        println!(
            "rapier substeps={substeps:2} iterations={iters}     {horizon:5}  {:?} | {:?}",
            max_diff(&t, &ref_exact, horizon),
            max_diff(&t, &sie_h, horizon)
        );
    }
}
