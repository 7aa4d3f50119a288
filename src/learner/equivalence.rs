//! The batched layout against the per-demon reference: bit-identical
//! weights, traces and action values after thousands of real Mountain Car
//! transitions (tolerance: zero, compared as bit patterns).

use super::{
    BatchedGq, GqLambda, GreedyTies, Layout, LearnerSpec, OffPolicyLearner, PerDemonGq, Tdc,
    TraceForm, Transition,
};
use crate::features::FeatureMap;
use crate::test_stream::{mountain_car_tile_coder, DemonSet, Recorded};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Demon `d`'s θ through the learner's weight view.
fn theta(l: &dyn OffPolicyLearner, d: usize) -> Vec<f64> {
    super::weights_of(l, "theta", d)
}

/// Demon `d`'s w through the learner's weight view.
fn secondary(l: &dyn OffPolicyLearner, d: usize) -> Vec<f64> {
    super::weights_of(l, "w", d)
}

/// 13 demons: the bench's shaped demons, except that every fourth one
/// gets reward 0 throughout. Its action values stay exactly tied at zero, so
/// under the uniform tie rule its trace is never cut (ρ = 1 for every
/// action) and lives for a whole episode, while the others are cut by
/// every non-greedy action: the cuts differ widely between demons.
const DEMONS: usize = 13;

/// Step `i` of `s` as every learner sees it: the behaviour uniform over the
/// three actions, and the rewards of `demons` shaped with `gamma`, written
/// into `out`, every fourth demon's set to 0 (see [`DEMONS`]).
fn transition<'a>(
    demons: &DemonSet,
    gamma: f64,
    s: &'a Recorded,
    i: usize,
    out: &'a mut [f64],
) -> Transition<'a> {
    let st = s.steps[i];
    demons.rewards(
        st.reward,
        gamma,
        &s.phi[st.obs],
        &s.phi[st.next],
        st.terminal,
        out,
    );
    for (d, r) in out.iter_mut().enumerate() {
        if d % 4 == 3 {
            *r = 0.0;
        }
    }
    Transition {
        active: s.features(st.obs),
        action: st.action,
        behaviour_prob: 1.0 / 3.0,
        rewards: out,
        next_active: s.features(st.next),
        terminal: st.terminal,
    }
}

/// Builds `a` and `b` for [`DEMONS`] demons and steps them through `stream`
/// in lock-step, calling `check` after every `every` steps (and at the end).
/// Returns the two learners.
fn lockstep(
    a: &dyn LearnerSpec,
    b: &dyn LearnerSpec,
    stream: &Recorded,
    every: usize,
    check: &mut dyn FnMut(&dyn OffPolicyLearner, &dyn OffPolicyLearner, usize),
) -> (Box<dyn OffPolicyLearner>, Box<dyn OffPolicyLearner>) {
    let (mut a, mut b) = (a.build(stream.shape(DEMONS)), b.build(stream.shape(DEMONS)));
    step_together(a.as_mut(), b.as_mut(), stream, DEMONS, every, check);
    (a, b)
}

/// Steps two built learners of `n` demons through `stream` in lock-step
/// (γ = 0.99 for the shaping), calling `check` every `every` steps.
fn step_together(
    a: &mut dyn OffPolicyLearner,
    b: &mut dyn OffPolicyLearner,
    stream: &Recorded,
    n: usize,
    every: usize,
    check: &mut dyn FnMut(&dyn OffPolicyLearner, &dyn OffPolicyLearner, usize),
) {
    let demons = DemonSet::new(n);
    a.start_episode();
    b.start_episode();
    let mut r = vec![0.0; n];
    for i in 0..stream.steps.len() {
        let st = stream.steps[i];
        let t = transition(&demons, 0.99, stream, i, &mut r);
        a.update(&t);
        b.update(&t);
        if st.last {
            a.start_episode();
            b.start_episode();
        }
        if (i + 1) % every == 0 || i + 1 == stream.steps.len() {
            check(a, b, i);
        }
    }
}

/// Every demon's θ identical, and `Q` identical through `q_values`,
/// `q_all` and `q_members` on a 25×25 grid of Mountain Car states.
fn same_q(a: &dyn OffPolicyLearner, b: &dyn OffPolicyLearner, step: usize) {
    for d in 0..DEMONS {
        assert_eq!(
            bits(&theta(a, d)),
            bits(&theta(b, d)),
            "θ, demon {d}, step {step}"
        );
    }
    let (mut qa, mut qb) = (vec![0.0; DEMONS * 3], vec![0.0; DEMONS * 3]);
    let members = [5, 0, 12, 3];
    let (mut ma, mut mb) = (vec![0.0; 12], vec![0.0; 12]);
    on_grid(&mut |obs, x| {
        a.q_all(x, &mut qa);
        b.q_all(x, &mut qb);
        assert_eq!(bits(&qa), bits(&qb), "q_all at {obs:?}, step {step}");
        for d in 0..DEMONS {
            let mut q = [0.0; 3];
            a.q_values(d, x, &mut q);
            assert_eq!(bits(&q), bits(&qa[d * 3..d * 3 + 3]));
        }
        a.q_members(&members, x, &mut ma);
        b.q_members(&members, x, &mut mb);
        assert_eq!(bits(&ma), bits(&mb));
        for (m, &d) in members.iter().enumerate() {
            assert_eq!(bits(&ma[m * 3..m * 3 + 3]), bits(&qa[d * 3..d * 3 + 3]));
        }
    });
}

/// Calls `f(observation, active features)` on a 25×25 grid of Mountain Car
/// states (the paper's tile coder).
fn on_grid(f: &mut dyn FnMut(&[f64; 2], &[usize])) {
    let mut coder = mountain_car_tile_coder();
    let mut x = vec![0; coder.num_active()];
    for ix in 0..25 {
        for iv in 0..25 {
            let obs = [
                -1.2 + 1.8 * ix as f64 / 24.0,
                -0.07 + 0.14 * iv as f64 / 24.0,
            ];
            assert!(coder.active(&obs, &mut x).is_ok());
            f(&obs, &x);
        }
    }
}

/// Streams: the paper's task (no terminal in 6000 random steps, time-outs
/// every 500), and a near goal (`x ≥ −0.42`) so that terminal transitions
/// occur too.
fn streams() -> Vec<Recorded> {
    let far = Recorded::mountain_car(6000, 500, 0.6, 7);
    let near = Recorded::mountain_car(6000, 500, -0.42, 8);
    let ends = near.steps.iter().filter(|s| s.terminal).count();
    assert!(ends > 10, "{ends} terminal transitions");
    vec![far, near]
}

#[test]
fn batched_tdc_is_bit_identical_to_the_reference() {
    for stream in streams() {
        for ties in [GreedyTies::Uniform, GreedyTies::First] {
            let fast = Tdc::new(0.1, 0.01, 0.99).with_ties(ties);
            let reference = Tdc::new(0.1, 0.01, 0.99)
                .with_ties(ties)
                .with_layout(Layout::PerDemon);
            let (fast, reference) = lockstep(&fast, &reference, &stream, 1000, &mut same_q);
            for d in 0..DEMONS {
                assert_eq!(
                    bits(&secondary(fast.as_ref(), d)),
                    bits(&secondary(reference.as_ref(), d))
                );
            }
            assert!(theta(fast.as_ref(), 1).iter().any(|&x| x != 0.0));
        }
    }
}

#[test]
fn batched_gq_lambda_is_bit_identical_to_the_reference() {
    for stream in streams() {
        for ties in [GreedyTies::Uniform, GreedyTies::First] {
            for (lambda, form) in [
                (0.0, TraceForm::RhoOnOldTrace),
                (0.4, TraceForm::RhoOnOldTrace),
                (0.9, TraceForm::RhoOnOldTrace),
                (0.0, TraceForm::RhoOnWholeTrace),
                (0.9, TraceForm::RhoOnWholeTrace),
            ] {
                let spec = GqLambda::new(0.1, 0.01, 0.99, lambda)
                    .with_ties(ties)
                    .with_trace_form(form);
                let demons = DemonSet::new(DEMONS);
                let shape = stream.shape(DEMONS);
                let mut fast: BatchedGq<f64> = spec.batched(shape);
                let mut reference: PerDemonGq = spec.per_demon(shape);
                fast.start_episode();
                reference.start_episode();
                let mut r = vec![0.0; DEMONS];
                let (mut longest, mut cuts) = (0, 0);
                let mut before = [0; DEMONS];
                for i in 0..stream.steps.len() {
                    let st = stream.steps[i];
                    let t = transition(&demons, 0.99, &stream, i, &mut r);
                    fast.update(&t);
                    reference.update(&t);
                    for d in 0..DEMONS {
                        let n = reference.trace_len(d);
                        assert_eq!(fast.trace_len(d), n, "trace length, demon {d}, step {i}");
                        longest = longest.max(n);
                        cuts += usize::from(n <= 10 && before[d] > 10);
                        before[d] = n;
                    }
                    if i % 97 == 0 {
                        for d in 0..DEMONS {
                            assert_eq!(bits(&fast.trace(d)), bits(&reference.trace(d)));
                        }
                    }
                    if st.last {
                        fast.start_episode();
                        reference.start_episode();
                    }
                    if (i + 1) % 1500 == 0 {
                        same_q(&fast, &reference, i);
                        for d in 0..DEMONS {
                            assert_eq!(
                                bits(&secondary(&fast, d)),
                                bits(&secondary(&reference, d)),
                                "w, demon {d}, step {i}"
                            );
                        }
                    }
                }
                same_q(&fast, &reference, stream.steps.len());
                if lambda > 0.0 {
                    // Traces were cut many times, and some lived long.
                    assert!(cuts > 100, "cuts {cuts}");
                    if ties == GreedyTies::Uniform {
                        assert!(longest > 100, "longest trace {longest}");
                    }
                } else {
                    assert!(longest <= 10);
                }
            }
        }
    }
}

#[test]
fn lockstep_helper_compares_tdc_and_gq_zero() {
    // Greedy-GQ(0) and TDC take the same steps in the batched layout too.
    let stream = Recorded::mountain_car(3000, 400, -0.42, 9);
    let gq = GqLambda::new(0.1, 0.01, 0.99, 0.0);
    let tdc = Tdc::new(0.1, 0.01, 0.99);
    let (gq, tdc) = lockstep(&gq, &tdc, &stream, 3000, &mut same_q);
    assert_eq!(
        bits(&secondary(gq.as_ref(), 2)),
        bits(&secondary(tdc.as_ref(), 2))
    );
}

/// `max |a − b| / max(1, |b|)` over `Q` on the 25×25 grid, all demons.
fn max_rel_q_diff(a: &dyn OffPolicyLearner, b: &dyn OffPolicyLearner) -> f64 {
    let (mut qa, mut qb) = (vec![0.0; DEMONS * 3], vec![0.0; DEMONS * 3]);
    let mut worst = 0.0f64;
    on_grid(&mut |_, x| {
        a.q_all(x, &mut qa);
        b.q_all(x, &mut qb);
        for (&u, &v) in qa.iter().zip(&qb) {
            worst = worst.max((u - v).abs() / v.abs().max(1.0));
        }
    });
    worst
}

#[test]
fn f32_batched_learners_stay_close_to_the_f64_reference() {
    use super::Precision;
    for stream in streams() {
        for lambda in [0.0, 0.4, 0.9] {
            let make = |layout, precision| {
                GqLambda::new(0.1, 0.01, 0.99, lambda)
                    .with_layout(layout)
                    .with_precision(precision)
            };
            let fast = make(Layout::Batched, Precision::F32);
            let reference = make(Layout::PerDemon, Precision::F64);
            let mut worst = 0.0f64;
            lockstep(&fast, &reference, &stream, 1000, &mut |a, b, _| {
                worst = worst.max(max_rel_q_diff(a, b));
            });
            eprintln!("GQ({lambda}) f32 vs f64: max relative Q difference {worst:.3e}");
            let tol = if lambda > 0.5 {
                F32_TOL_LONG_TRACES
            } else {
                F32_TOL
            };
            assert!(worst < tol, "GQ({lambda}): {worst:e}");
            assert!(worst > 0.0, "f32 must round somewhere");
        }
        let fast = Tdc::new(0.1, 0.01, 0.99).with_precision(Precision::F32);
        let reference = Tdc::new(0.1, 0.01, 0.99).with_layout(Layout::PerDemon);
        let mut worst = 0.0f64;
        lockstep(&fast, &reference, &stream, 1000, &mut |a, b, _| {
            worst = worst.max(max_rel_q_diff(a, b));
        });
        eprintln!("TDC f32 vs f64: max relative Q difference {worst:.3e}");
        assert!(worst < F32_TOL, "TDC: {worst:e}");
    }
}

/// Tolerance of the f32 comparison, relative (absolute below |Q| = 1):
/// measured ≤ 3.9e-6 for TDC and GQ(λ ≤ 0.4) on both streams, so 1e-4
/// leaves a 25× margin yet fails on any f32 arithmetic bug (a wrong step or
/// a lost term moves Q by far more).
const F32_TOL: f64 = 1e-4;

/// The same for λ = 0.9 (measured 2.9e-3 and 5.3e-4): traces of over 100
/// entries amplify rounding, and once two action values are within
/// rounding of each other a greedy decision (hence ρ and a cut) can differ,
/// after which the two trajectories part slowly.
const F32_TOL_LONG_TRACES: f64 = 1e-2;

#[test]
fn batched_layout_is_bit_identical_for_every_demon_count() {
    // Demon counts that exercise every row shape: no padding (2, 5), padded
    // to whole vectors (20 → 24, 27 → 32), whole register blocks plus a
    // remainder (24, 40), one wide block of 64 plus a remainder (80),
    // several wide blocks plus a remainder (200), as TDC and GQ(λ).
    let stream = Recorded::mountain_car(3000, 500, -0.42, 10);
    for n in [2, 5, 20, 27, 40, 80, 200] {
        let specs: Vec<(Box<dyn LearnerSpec>, Box<dyn LearnerSpec>)> = vec![
            (
                Box::new(GqLambda::new(0.1, 0.01, 0.99, 0.6)),
                Box::new(GqLambda::new(0.1, 0.01, 0.99, 0.6).with_layout(Layout::PerDemon)),
            ),
            (
                Box::new(Tdc::new(0.1, 0.01, 0.99)),
                Box::new(Tdc::new(0.1, 0.01, 0.99).with_layout(Layout::PerDemon)),
            ),
            (
                Box::new(GqLambda::new(0.1, 0.01, 0.99, 0.6).with_ties(GreedyTies::First)),
                Box::new(
                    GqLambda::new(0.1, 0.01, 0.99, 0.6)
                        .with_ties(GreedyTies::First)
                        .with_layout(Layout::PerDemon),
                ),
            ),
        ];
        for (fast, reference) in &specs {
            let steps = stream.steps.len();
            let mut fast = fast.build(stream.shape(n));
            let mut reference = reference.build(stream.shape(n));
            step_together(
                fast.as_mut(),
                reference.as_mut(),
                &stream,
                n,
                steps,
                &mut |_, _, _| {},
            );
            for d in 0..n {
                assert_eq!(
                    bits(&theta(fast.as_ref(), d)),
                    bits(&theta(reference.as_ref(), d)),
                    "{n} demons, demon {d}"
                );
            }
            let x = stream.features(stream.steps[100].obs);
            let (mut qa, mut qb) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
            fast.q_all(x, &mut qa);
            reference.q_all(x, &mut qb);
            assert_eq!(bits(&qa), bits(&qb), "{n} demons");
            // The last demon with a reward (every fourth one has reward 0,
            // see `rewards`) has learned something.
            let last = (0..n).rev().find(|d| d % 4 != 3).unwrap_or(0);
            assert!(theta(fast.as_ref(), last).iter().any(|&v| v != 0.0));
        }
    }
}

#[test]
fn batched_gq_lambda_is_bit_identical_when_a_feature_repeats() {
    // A feature map may list one index twice (a hashing collision): the
    // reference then accumulates its trace, its Q term and its w update
    // twice. The batched learner must do the same, with the same bits. Every
    // step here lists its first feature again at the end, and its fourth
    // again in the middle.
    let stream = Recorded::mountain_car(4000, 400, -0.42, 11);
    let twice = |x: &[usize]| {
        let mut v = x.to_vec();
        v.insert(5, x[3]);
        v.push(x[0]);
        v
    };
    for n in [DEMONS, 40] {
        for (lambda, form) in [
            (0.6, TraceForm::RhoOnOldTrace),
            (0.6, TraceForm::RhoOnWholeTrace),
        ] {
            let spec = GqLambda::new(0.1, 0.01, 0.99, lambda).with_trace_form(form);
            let mut shape = stream.shape(n);
            shape.num_active += 2;
            let mut fast: BatchedGq<f64> = spec.batched(shape);
            let mut reference: PerDemonGq = spec.per_demon(shape);
            fast.start_episode();
            reference.start_episode();
            let demons = DemonSet::new(n);
            let mut r = vec![0.0; n];
            for i in 0..stream.steps.len() {
                let st = stream.steps[i];
                let t = transition(&demons, 0.99, &stream, i, &mut r);
                let (x, x_next) = (twice(t.active), twice(t.next_active));
                let t = Transition {
                    active: &x,
                    next_active: &x_next,
                    ..t
                };
                fast.update(&t);
                reference.update(&t);
                if st.last {
                    fast.start_episode();
                    reference.start_episode();
                }
            }
            for d in 0..n {
                let what = format!("{n} demons, {form:?}, demon {d}");
                assert_eq!(
                    bits(&theta(&fast, d)),
                    bits(&theta(&reference, d)),
                    "θ {what}"
                );
                assert_eq!(
                    bits(&secondary(&fast, d)),
                    bits(&secondary(&reference, d)),
                    "w {what}"
                );
            }
            assert!(secondary(&fast, 1).iter().any(|&v| v != 0.0));
        }
    }
}
