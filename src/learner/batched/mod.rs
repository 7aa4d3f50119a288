//! The batched (feature-major) runtimes of [`super::GqLambda`] and
//! [`super::Tdc`]: [`BatchedGq`] and [`BatchedTdc`], in f64 or f32
//! ([`Real`]).
//!
//! # Layout
//!
//! Every weight vector of every demon lives in one array, **feature-major**:
//! the row of state-action feature `j = a · num_features + i` holds the
//! `num_demons` weights of that feature, one column per demon
//! (`θ[j · num_demons + d]`). One active tile therefore touches one
//! contiguous run of `num_demons` values, which the compiler vectorises, and
//! a step touches `O(num_actions · num_active + trace)` rows whatever the
//! number of demons.
//!
//! # Traces
//!
//! The eligibility traces are a dense feature-major array `e` (same layout)
//! plus a **shared history** of the last steps: one entry per active feature
//! of each step, `(j, t, p)` with `j` the state-action feature, `t` the step
//! and `p` the previous step at which `j` was accumulated (0 if none since
//! the history began). Each demon `d` keeps only its *cut* `c_d`: the step
//! since which its trace has not been cut (`γλρ_d = 0`, i.e. a non-greedy
//! behaviour action for that demon). Then, for demon `d`:
//!
//! - its trace holds exactly the features of the history entries with
//!   `t ≥ c_d`, and an entry is the **first** accumulation of `j` since the
//!   cut iff `p < c_d ≤ t`;
//! - the history is needed only back to `min_d c_d`: older entries are
//!   dropped, and an entry with `p < min_d c_d` is the first occurrence of
//!   its feature in the kept history, so these entries list every non-zero
//!   trace row exactly once (the *union*).
//!
//! The per-weight arithmetic is that of the per-demon reference, so the two
//! layouts agree **bit for bit**:
//!
//! - decay: `e[j, d] ← 0` if `γλρ_d = 0`, else `e[j, d] · γλρ_d`, over the
//!   union (entries outside a demon's trace are exact zeros and stay zero);
//! - accumulate: `e[j, d] += 1` (or `+= ρ_d` with
//!   [`TraceForm::RhoOnWholeTrace`](super::TraceForm::RhoOnWholeTrace); a zero ρ_d cuts the trace as the decay
//!   does, and the current step's entries stay listed with value zero, as in
//!   the reference);
//! - `wᵀe` of demon `d` sums `w[j, d] · e[j, d]` over the entries with
//!   `p < c_d ≤ t`, in history order: the order in which the reference's
//!   sparse trace lists its indices (first accumulation since the cut, in
//!   tiling order within a step);
//! - `θ += αδ e` and `w += βδ e` over the union: a demon whose trace lacks a
//!   row adds an exact zero, which never changes a weight (weights are never
//!   `−0.0`).
//!
//! `Q` sums the active weights in tiling order from `0.0`, as the reference
//! does. Nothing allocates per step once the history has reached its
//! longest length (it is preallocated to a generous size and only grows if a
//! trace outlives it).

use super::GreedyTies;
use num_traits::Float;
use std::fmt::Debug;
use std::ops::{AddAssign, MulAssign, SubAssign};

/// The [`OffPolicyLearner`](crate::learner::OffPolicyLearner) methods both
/// batched learners answer from their `shape` and [`Columns`] alone: the
/// shape, every Q read and the weight views. Invoked inside each trait impl.
macro_rules! column_reads {
    () => {
        $crate::learner::state_by_weights!();

        fn shape(&self) -> LearnerShape {
            self.shape
        }

        fn q_values(&self, demon: usize, active: &[usize], out: &mut [f64]) {
            self.cols.q_values(demon, active, out)
        }

        fn q_all(&self, active: &[usize], out: &mut [f64]) {
            self.cols.q_all(active, out)
        }

        fn q_members(&self, members: &[usize], active: &[usize], out: &mut [f64]) {
            self.cols.q_members(members, active, out)
        }

        fn weight_names(&self) -> &'static [&'static str] {
            &["theta", "w"]
        }

        fn read_weights(&self, name: &str, demon: usize, out: &mut [f64]) -> bool {
            self.cols.read(name, demon, out)
        }

        fn write_weights(&mut self, name: &str, demon: usize, values: &[f64]) -> bool {
            self.cols.write(name, demon, values)
        }

        fn find_unhealthy(&self, bound: f64, skip: &[bool]) -> Option<(usize, f64)> {
            self.cols.find_unhealthy(bound, skip)
        }
    };
}
use column_reads;

mod gq;
mod tdc;

pub use gq::BatchedGq;
pub use tdc::BatchedTdc;

mod sealed {
    /// Only f64 and f32 are [`super::Real`].
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for f32 {}
}

/// The floating-point type of the batched weights: `f64` (the default,
/// bit-identical to the per-demon reference) or `f32` (half the bytes,
/// twice the lanes per vector instruction; see [`super::Precision`]).
/// Implemented for `f64` and `f32` only (sealed).
pub trait Real:
    sealed::Sealed + Float + AddAssign + SubAssign + MulAssign + Default + Debug + Send + Sync + 'static
{
    /// What a demon's cut is compared as, in the masked `wᵀe` terms: exact
    /// for every step offset that can occur.
    type Cut: Copy + PartialOrd + Default + Debug + Send + Sync;
    /// `x` rounded to this type.
    fn of(x: f64) -> Self;
    /// This value as f64 (exact).
    fn wide(self) -> f64;
    /// A step offset (`step − min cut`) as a [`Real::Cut`].
    fn cut(offset: u64) -> Self::Cut;
    /// `x` if `keep`, else `+0.0`, branch-free (adding `+0.0` leaves a
    /// sum's bits unchanged).
    fn keep_if(x: Self, keep: bool) -> Self;
}

impl Real for f64 {
    /// Exact below 2⁵³.
    type Cut = f64;
    #[inline(always)]
    fn of(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
    #[inline(always)]
    fn cut(offset: u64) -> f64 {
        offset as f64
    }
    #[inline(always)]
    fn keep_if(x: f64, keep: bool) -> f64 {
        f64::from_bits(x.to_bits() & u64::from(keep).wrapping_neg())
    }
}

impl Real for f32 {
    /// Same width as the f32 lanes (so the masks vectorise with them); an
    /// offset is at most the history's length in steps, which no memory
    /// holds 2³² of.
    type Cut = u32;
    #[inline(always)]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn cut(offset: u64) -> u32 {
        u32::try_from(offset).unwrap_or(u32::MAX)
    }
    #[inline(always)]
    fn keep_if(x: f32, keep: bool) -> f32 {
        f32::from_bits(x.to_bits() & u32::from(keep).wrapping_neg())
    }
}

/// The row length for `real` demons: from one vector's worth of demons on
/// (64 bytes: 8 f64 or 16 f32), rounded up to a multiple of it, so that
/// every pass over a row is whole vectors with no scalar remainder
/// (measured: `docs/performance.md`, "Rows padded to whole vectors"). The
/// extra columns are demons with reward 0 and no effect on the real ones:
/// columns never mix, the history window is taken over the real demons'
/// cuts only, and a padded column stays exactly zero (δ = 0 throughout).
fn padded<T>(real: usize) -> usize {
    let lanes = (64 / std::mem::size_of::<T>()).max(1);
    if real < lanes {
        real
    } else {
        real.div_ceil(lanes) * lanes
    }
}

/// The planned bytes of a batched learner of `T` for `shape` (see
/// [`LearnerSpec::state_bytes`](crate::learner::LearnerSpec::state_bytes)):
/// `vectors` weight-sized vectors over the padded columns, the per-demon
/// scratch and, with `history`, GQ(λ)'s `last_seen` and trace history at
/// their built capacity. Saturates.
pub(crate) fn planned_bytes<T>(
    shape: crate::learner::LearnerShape,
    vectors: u64,
    history: bool,
) -> u64 {
    let nw = shape.num_weights() as u64;
    let nd = padded::<T>(shape.num_demons) as u64;
    let t = std::mem::size_of::<T>() as u64;
    let columns = vectors
        .saturating_mul(t)
        .saturating_mul(nw)
        .saturating_mul(nd);
    // scratch and per-demon scalars: a generous bound of 16 values per
    // action and demon
    let scratch = 16u64
        .saturating_mul(shape.num_actions as u64 + 1)
        .saturating_mul(nd)
        .saturating_mul(8);
    let shared = if history {
        let entries = (64u64.saturating_mul(shape.num_active as u64)).max(nw);
        nw.saturating_mul(8)
            .saturating_add(entries.saturating_mul(3 * 8))
    } else {
        0
    };
    columns.saturating_add(scratch).saturating_add(shared)
}

/// One feature-major row: `v[j · nd .. (j + 1) · nd]`.
#[inline(always)]
fn row<T>(v: &[T], j: usize, nd: usize) -> &[T] {
    &v[j * nd..(j + 1) * nd]
}

/// One mutable feature-major row.
#[inline(always)]
fn row_mut<T>(v: &mut [T], j: usize, nd: usize) -> &mut [T] {
    &mut v[j * nd..(j + 1) * nd]
}

/// `acc[d] += x[d]`.
#[inline(always)]
fn add_into<T: Real>(acc: &mut [T], x: &[T]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a += v;
    }
}

/// `acc[d] -= x[d]`.
#[inline(always)]
fn sub_into<T: Real>(acc: &mut [T], x: &[T]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a -= v;
    }
}

/// `out[d] = k · x[d]`.
#[inline(always)]
fn scale_into<T: Real>(out: &mut [T], k: T, x: &[T]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = k * v;
    }
}

/// Demons per register block of [`sum_rows`] and [`sub_rows`] for short
/// rows.
const BLOCK: usize = 16;

/// Demons per register block for rows of more than [`WIDE_FROM`] demons:
/// 512 bytes of f64 (eight 64-byte vectors), long enough runs of each row for
/// the hardware prefetcher, few enough values to stay in registers.
const WIDE_BLOCK: usize = 64;

/// Rows longer than this use [`WIDE_BLOCK`].
const WIDE_FROM: usize = 4 * BLOCK;

/// `acc[d] = Σ_k m[(base + active[k]) · nd + d]`, summed in the order of
/// `active` from 0 for every demon `d < nd` (the same additions, in the same
/// order, as `fill(0)` followed by one [`add_into`] per row). The demons are
/// taken in blocks of [`BLOCK`] (or [`WIDE_BLOCK`] for long rows) held in
/// registers across all the rows, so each row costs its loads only, not a
/// load and store of `acc` as well (measured: `docs/performance.md`,
/// "Register blocks").
#[inline]
fn sum_rows<T: Real>(m: &[T], base: usize, active: &[usize], nd: usize, acc: &mut [T]) {
    if nd > WIDE_FROM {
        sum_rows_blocked::<T, WIDE_BLOCK>(m, base, active, nd, acc);
    } else {
        sum_rows_blocked::<T, BLOCK>(m, base, active, nd, acc);
    }
}

/// [`sum_rows`] in blocks of `B` demons.
#[inline(always)]
fn sum_rows_blocked<T: Real, const B: usize>(
    m: &[T],
    base: usize,
    active: &[usize],
    nd: usize,
    acc: &mut [T],
) {
    let full = nd - nd % B;
    let mut c = 0;
    while c < full {
        let mut a = [T::zero(); B];
        for &i in active {
            let start = (base + i) * nd + c;
            let r = &m[start..start + B];
            for (x, &v) in a.iter_mut().zip(r) {
                *x += v;
            }
        }
        acc[c..c + B].copy_from_slice(&a);
        c += B;
    }
    if full < nd {
        let tail = &mut acc[full..nd];
        tail.fill(T::zero());
        for &i in active {
            let start = (base + i) * nd;
            add_into(tail, &m[start + full..start + nd]);
        }
    }
}

/// `m[(base + active[k]) · nd + d] −= v[d]` for every `k` and demon `d`
/// (the same subtractions as one [`sub_into`] per row), `v` held in
/// registers block by block ([`BLOCK`], or [`WIDE_BLOCK`] for long rows).
#[inline]
fn sub_rows<T: Real>(m: &mut [T], base: usize, active: &[usize], nd: usize, v: &[T]) {
    if nd > WIDE_FROM {
        sub_rows_blocked::<T, WIDE_BLOCK>(m, base, active, nd, v);
    } else {
        sub_rows_blocked::<T, BLOCK>(m, base, active, nd, v);
    }
}

/// [`sub_rows`] in blocks of `B` demons.
#[inline(always)]
fn sub_rows_blocked<T: Real, const B: usize>(
    m: &mut [T],
    base: usize,
    active: &[usize],
    nd: usize,
    v: &[T],
) {
    let full = nd - nd % B;
    let mut c = 0;
    while c < full {
        let mut b = [T::zero(); B];
        b.copy_from_slice(&v[c..c + B]);
        for &i in active {
            let start = (base + i) * nd + c;
            for (x, &y) in m[start..start + B].iter_mut().zip(&b) {
                *x -= y;
            }
        }
        c += B;
    }
    if full < nd {
        for &i in active {
            let start = (base + i) * nd;
            sub_into(&mut m[start + full..start + nd], &v[full..nd]);
        }
    }
}

/// Feature-major primary and secondary weights of every demon.
#[derive(Clone, Debug, Default)]
pub(crate) struct Columns<T> {
    /// State features per action block.
    pub(crate) nf: usize,
    /// Actions.
    pub(crate) na: usize,
    /// The row length: the demons, padded (see [`padded`]).
    pub(crate) nd: usize,
    /// The real demons (the first `real` columns).
    pub(crate) real: usize,
    /// θ, `(num_actions · num_features) × num_demons`.
    pub(crate) theta: Vec<T>,
    /// w, same layout.
    pub(crate) w: Vec<T>,
}

impl<T: Real> Columns<T> {
    fn new(nf: usize, na: usize, real: usize) -> Self {
        let nd = padded::<T>(real);
        Self {
            nf,
            na,
            nd,
            real,
            theta: vec![T::zero(); nf * na * nd],
            w: vec![T::zero(); nf * na * nd],
        }
    }

    /// Demon `d`'s column of `v`, action-major (`[a · nf + i]`).
    pub(crate) fn column(&self, v: &[T], d: usize) -> Vec<f64> {
        (0..self.nf * self.na)
            .map(|j| v[j * self.nd + d].wide())
            .collect()
    }

    /// `Q_d(s, b)` for one demon: `out[b]`, summed in the order of `active`.
    pub(crate) fn q_values(&self, d: usize, active: &[usize], out: &mut [f64]) {
        let nd = self.nd;
        for (b, q) in out.iter_mut().enumerate() {
            let base = b * self.nf;
            let mut sum = T::zero();
            for &i in active {
                sum += self.theta[(base + i) * nd + d];
            }
            *q = sum.wide();
        }
    }

    /// Every demon's `Q(s, ·)`, demon-major (`out[d · na + b]`).
    pub(crate) fn q_all(&self, active: &[usize], out: &mut [f64]) {
        let (nd, na) = (self.nd, self.na);
        for b in 0..na {
            for d in 0..self.real {
                out[d * na + b] = 0.0;
            }
            for &i in active {
                let r = &row(&self.theta, b * self.nf + i, nd)[..self.real];
                // Summed in T (the f64 output holds a T exactly), as the
                // learner's own sums are.
                for (d, &v) in r.iter().enumerate() {
                    let o = &mut out[d * na + b];
                    *o = (T::of(*o) + v).wide();
                }
            }
        }
    }

    /// The `Q(s, ·)` of the listed demons, member-major
    /// (`out[m · na + b]` for `members[m]`).
    pub(crate) fn q_members(&self, members: &[usize], active: &[usize], out: &mut [f64]) {
        let (nd, na) = (self.nd, self.na);
        for b in 0..na {
            for m in 0..members.len() {
                out[m * na + b] = 0.0;
            }
            for &i in active {
                let r = row(&self.theta, b * self.nf + i, nd);
                for (m, &d) in members.iter().enumerate() {
                    let o = &mut out[m * na + b];
                    *o = (T::of(*o) + r[d]).wide();
                }
            }
        }
    }

    /// The weight vector called `name` (`"theta"` or `"w"`).
    fn named(&self, name: &str) -> Option<&[T]> {
        match name {
            "theta" => Some(&self.theta),
            "w" => Some(&self.w),
            _ => None,
        }
    }

    /// [`OffPolicyLearner::read_weights`]: demon `d`'s column of `name`.
    pub(crate) fn read(&self, name: &str, d: usize, out: &mut [f64]) -> bool {
        let Some(v) = self.named(name) else {
            return false;
        };
        if d >= self.real || out.len() != self.nf * self.na {
            return false;
        }
        for (j, o) in out.iter_mut().enumerate() {
            *o = v[j * self.nd + d].wide();
        }
        true
    }

    /// [`OffPolicyLearner::write_weights`]: sets demon `d`'s column of
    /// `name` (rounded to `T`).
    pub(crate) fn write(&mut self, name: &str, d: usize, values: &[f64]) -> bool {
        if d >= self.real || values.len() != self.nf * self.na {
            return false;
        }
        let v = match name {
            "theta" => &mut self.theta,
            "w" => &mut self.w,
            _ => return false,
        };
        for (j, &x) in values.iter().enumerate() {
            v[j * self.nd + d] = T::of(x);
        }
        true
    }

    /// [`OffPolicyLearner::find_unhealthy`] over θ, row by row in place:
    /// the first bad value of each demon in action-major order, then the
    /// lowest such demon.
    pub(crate) fn find_unhealthy(&self, bound: f64, skip: &[bool]) -> Option<(usize, f64)> {
        let bad = |x: f64| !(x.is_finite() && x.abs() <= bound);
        // Fast path: nothing bad anywhere (the usual case).
        if !self.theta.iter().any(|x| bad(x.wide())) {
            return None;
        }
        let mut first: Vec<Option<f64>> = vec![None; self.real];
        for row in self.theta.chunks_exact(self.nd.max(1)) {
            for (d, (slot, x)) in first.iter_mut().zip(row).enumerate() {
                if slot.is_none() && !skip.get(d).copied().unwrap_or(false) && bad(x.wide()) {
                    *slot = Some(x.wide());
                }
            }
        }
        first
            .iter()
            .enumerate()
            .find_map(|(d, v)| v.map(|v| (d, v)))
    }

    /// `q[b · nd + d] = Σ_k θ[(b · nf + active[k]), d]` for every action
    /// (summed in the order of `active`, from 0).
    #[inline]
    fn values_all_actions(&self, active: &[usize], q: &mut [T]) {
        let nd = self.nd;
        for b in 0..self.na {
            let acc = &mut q[b * nd..(b + 1) * nd];
            sum_rows(&self.theta, b * self.nf, active, nd, acc);
        }
    }
}

/// Per-demon scratch shared by both batched learners.
#[derive(Clone, Debug, Default)]
struct Scratch<T> {
    /// `Q(s, b)` per demon, action-major (`[b · nd + d]`).
    q_s: Vec<T>,
    /// `Q(s', b)`, same layout.
    q_next: Vec<T>,
    /// `π_d(b|s')`, same layout.
    pi_next: Vec<T>,
    /// `π_d(b|s)`, same layout.
    pi_s: Vec<T>,
    /// Per demon: the maximum action value (greedy scratch).
    max: Vec<T>,
    /// Per demon: `1/k` or a found-flag (greedy scratch).
    k: Vec<T>,
    /// Per demon: the greedy value of `s'`.
    v_next: Vec<T>,
    /// Per demon: δ.
    delta: Vec<T>,
    /// Per demon: a scaled step (αδ, βδ, …), reused.
    step: Vec<T>,
    /// Per demon: a correction coefficient, reused.
    coef: Vec<T>,
    /// Per demon: `wᵀφ`.
    w_phi: Vec<T>,
}

impl<T: Real> Scratch<T> {
    fn new(na: usize, nd: usize) -> Self {
        Self {
            q_s: vec![T::zero(); na * nd],
            q_next: vec![T::zero(); na * nd],
            pi_next: vec![T::zero(); na * nd],
            pi_s: vec![T::zero(); na * nd],
            max: vec![T::zero(); nd],
            k: vec![T::zero(); nd],
            v_next: vec![T::zero(); nd],
            delta: vec![T::zero(); nd],
            step: vec![T::zero(); nd],
            coef: vec![T::zero(); nd],
            w_phi: vec![T::zero(); nd],
        }
    }

    /// `greedy_policy` for every demon at once: `pi[b · nd + d]` from
    /// `q[b · nd + d]`, in passes over rows of demons (vectorised). Equal to
    /// [`super::greedy_policy`] for every finite `Q` (and for any `Q` that is not
    /// NaN for every action).
    #[inline]
    fn greedy_rows(q: &[T], nd: usize, ties: GreedyTies, pi: &mut [T], max: &mut [T], k: &mut [T]) {
        let na = q.len() / nd.max(1);
        max.fill(T::neg_infinity());
        for b in 0..na {
            for (m, &v) in max.iter_mut().zip(&q[b * nd..(b + 1) * nd]) {
                *m = if v > *m { v } else { *m };
            }
        }
        k.fill(T::zero());
        match ties {
            GreedyTies::Uniform => {
                for b in 0..na {
                    let qb = &q[b * nd..(b + 1) * nd];
                    for ((c, &v), &m) in k.iter_mut().zip(qb).zip(max.iter()) {
                        *c += if v == m { T::one() } else { T::zero() };
                    }
                }
                for c in k.iter_mut() {
                    *c = T::one() / *c;
                }
                for b in 0..na {
                    let qb = &q[b * nd..(b + 1) * nd];
                    let pb = &mut pi[b * nd..(b + 1) * nd];
                    for (((p, &v), &m), &c) in pb.iter_mut().zip(qb).zip(max.iter()).zip(k.iter()) {
                        *p = if v == m { c } else { T::zero() };
                    }
                }
            }
            GreedyTies::First => {
                for b in 0..na {
                    let qb = &q[b * nd..(b + 1) * nd];
                    let pb = &mut pi[b * nd..(b + 1) * nd];
                    for (((p, &v), &m), f) in
                        pb.iter_mut().zip(qb).zip(max.iter()).zip(k.iter_mut())
                    {
                        let is = (v == m) & (*f == T::zero());
                        *p = if is { T::one() } else { T::zero() };
                        *f = if is { T::one() } else { *f };
                    }
                }
            }
        }
    }

    /// The greedy policy at `s'` of every demon into `pi_next` and its value
    /// `Σ_{b: π>0} π(b) Q(s', b)` into `v_next` (0 when `terminal`), summed
    /// over `b` in order as the reference does.
    #[inline]
    fn next_values(&mut self, nd: usize, ties: GreedyTies, terminal: bool) {
        self.v_next.fill(T::zero());
        if terminal {
            return;
        }
        Self::greedy_rows(
            &self.q_next,
            nd,
            ties,
            &mut self.pi_next,
            &mut self.max,
            &mut self.k,
        );
        let na = self.q_next.len() / nd.max(1);
        for b in 0..na {
            let qb = &self.q_next[b * nd..(b + 1) * nd];
            let pb = &self.pi_next[b * nd..(b + 1) * nd];
            for ((v, &p), &q) in self.v_next.iter_mut().zip(pb).zip(qb) {
                *v += if p > T::zero() { p * q } else { T::zero() };
            }
        }
    }

    /// `θ[(b · nf + i), d] −= corr_d · π_d(b|s')` over `next_active`, action
    /// by action, skipping demons (and whole actions) where `π_d(b|s') = 0`
    /// as the reference does. `self.step` holds `corr_d`.
    fn correct(&mut self, cols: &mut Columns<T>, next_active: &[usize]) {
        let nd = cols.nd;
        for b in 0..cols.na {
            let pi = &self.pi_next[b * nd..(b + 1) * nd];
            for ((c, &p), &corr) in self.coef.iter_mut().zip(pi).zip(&self.step) {
                *c = if p > T::zero() { corr * p } else { T::zero() };
            }
            // Whether a real demon moves (padded columns never need to).
            let any = pi[..cols.real].iter().any(|&p| p > T::zero());
            if !any {
                continue;
            }
            sub_rows(&mut cols.theta, b * cols.nf, next_active, nd, &self.coef);
        }
    }
}
