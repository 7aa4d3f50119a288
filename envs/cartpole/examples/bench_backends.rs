//! Steps per second of each physics backend (a benchmark, not a test).
//!
//! ```sh
//! cargo run --release -p horde-cartpole --example bench_backends
//! ```
//!
//! Steps the full environment (`CartPole::step`: physics, soft sides,
//! termination) with seeded random actions, resetting on a drop, for about a
//! second per backend, and prints the best of three timings.

use horde::prelude::*;
use horde::rand::RngExt;
use horde_cartpole::{Analytic, CartPole, Integrator, PhysicsBackend, Rapier};
use std::time::Instant;

fn steps_per_second(physics: Box<dyn PhysicsBackend>, steps: usize) -> f64 {
    let mut env = CartPole::default();
    env.physics = physics;
    let mut rng = horde::rng::run_rng(1, 0, horde::rng::Stream::Environment);
    let mut act = horde::rng::run_rng(1, 0, horde::rng::Stream::Behaviour);
    let mut obs = [0.0; 4];
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        env.reset(&mut rng, &mut obs);
        let t = Instant::now();
        for _ in 0..steps {
            let a = act.random_range(0..2usize);
            match env.step(a, &mut rng, &mut obs) {
                Ok(out) if out.terminated => env.reset(&mut rng, &mut obs),
                Ok(_) => {}
                Err(e) => {
                    eprintln!("{e}");
                    return f64::NAN;
                }
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(obs);
    steps as f64 / best
}

fn main() {
    let cases: Vec<(&str, Box<dyn PhysicsBackend>, usize)> = vec![
        ("analytic euler", Box::new(Analytic::default()), 20_000_000),
        (
            "analytic semi_implicit_euler",
            Box::new(Analytic::new(Integrator::SemiImplicitEuler, 1)),
            20_000_000,
        ),
        (
            "analytic rk4",
            Box::new(Analytic::new(Integrator::Rk4, 1)),
            5_000_000,
        ),
        (
            "rapier (substeps 1, 4 iterations)",
            Box::new(Rapier::default()),
            200_000,
        ),
        (
            "rapier (substeps 10, 4 iterations)",
            Box::new(Rapier::new(10, 4)),
            20_000,
        ),
    ];
    println!("{:<36} {:>14}", "backend", "steps/s");
    for (name, physics, steps) in cases {
        println!("{name:<36} {:>14.3e}", steps_per_second(physics, steps));
    }
}
