//! The batched (feature-major) fast path of [`super::GqLambda`] and
//! [`super::Tdc`].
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
//!   [`TraceForm::RhoOnWholeTrace`]; a zero ρ_d cuts the trace as the decay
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

use super::{GreedyTies, TraceForm, Transition};
use num_traits::Float;
use std::fmt::Debug;
use std::ops::{AddAssign, MulAssign, SubAssign};

/// The floating-point type of the batched weights: `f64` (the default,
/// bit-identical to the per-demon reference) or `f32` (half the bytes,
/// twice the lanes per vector instruction; see [`super::Precision`]).
pub(crate) trait Real:
    Float + AddAssign + SubAssign + MulAssign + Default + Debug + Send + Sync + 'static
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

/// A batched learner in one of the two precisions (chosen once, in
/// `init`; the per-step work inside is monomorphic).
#[derive(Clone, Debug)]
pub(crate) enum Fast<A, B> {
    /// f64 weights.
    F64(A),
    /// f32 weights.
    F32(B),
}

/// Batched Greedy-GQ(λ) in either precision.
pub(crate) type GqFast = Fast<GqBatched<f64>, GqBatched<f32>>;
/// Batched TDC in either precision.
pub(crate) type TdcFast = Fast<TdcBatched<f64>, TdcBatched<f32>>;

/// The feature-major weights inside a batched learner.
pub(crate) trait HasColumns<T: Real> {
    /// θ and w of every demon.
    fn cols(&self) -> &Columns<T>;
}

impl<T: Real> HasColumns<T> for GqBatched<T> {
    fn cols(&self) -> &Columns<T> {
        &self.cols
    }
}

impl<T: Real> HasColumns<T> for TdcBatched<T> {
    fn cols(&self) -> &Columns<T> {
        &self.cols
    }
}

/// `each!(fast, f => body)`: `body` with `f` bound to the learner inside
/// a [`Fast`], whichever precision it has.
macro_rules! each {
    ($fast:expr, $f:ident => $body:expr) => {
        match $fast {
            $crate::learner::batched::Fast::F64($f) => $body,
            $crate::learner::batched::Fast::F32($f) => $body,
        }
    };
}
pub(crate) use each;

/// The reads both learners make of their weights, whichever the precision
/// (as f64).
impl<A: HasColumns<f64>, B: HasColumns<f32>> Fast<A, B> {
    /// Demon `d`'s θ, action-major.
    pub(crate) fn theta(&self, d: usize) -> Vec<f64> {
        each!(self, f => { let c = f.cols(); c.column(&c.theta, d) })
    }

    /// Demon `d`'s w, action-major.
    pub(crate) fn secondary(&self, d: usize) -> Vec<f64> {
        each!(self, f => { let c = f.cols(); c.column(&c.w, d) })
    }

    /// See [`Columns::q_values`].
    pub(crate) fn q_values(&self, d: usize, active: &[usize], out: &mut [f64]) {
        each!(self, f => f.cols().q_values(d, active, out))
    }

    /// See [`Columns::q_all`].
    pub(crate) fn q_all(&self, active: &[usize], out: &mut [f64]) {
        each!(self, f => f.cols().q_all(active, out))
    }

    /// See [`Columns::q_members`].
    pub(crate) fn q_members(&self, members: &[usize], active: &[usize], out: &mut [f64]) {
        each!(self, f => f.cols().q_members(members, active, out))
    }

    /// Bytes of one weight (8 for f64, 4 for f32).
    pub(crate) fn weight_bytes(&self) -> usize {
        match self {
            Fast::F64(_) => std::mem::size_of::<f64>(),
            Fast::F32(_) => std::mem::size_of::<f32>(),
        }
    }
}

/// The row length for `real` demons: from one vector's worth of demons on
/// (64 bytes: 8 f64 or 16 f32), rounded up to a multiple of it, so that
/// every pass over a row is whole vectors with no scalar remainder (31
/// demons run at ~16 M demon-updates/s, 32 at ~20 M). The extra columns are
/// demons with reward 0 and no effect on the real ones: columns never mix,
/// the history window is taken over the real demons' cuts only, and a
/// padded column stays exactly zero (δ = 0 throughout).
fn padded<T>(real: usize) -> usize {
    let lanes = (64 / std::mem::size_of::<T>()).max(1);
    if real < lanes {
        real
    } else {
        real.div_ceil(lanes) * lanes
    }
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

/// `acc[d] += s[d] · x[d]`.
#[inline(always)]
fn add_scaled<T: Real>(acc: &mut [T], s: &[T], x: &[T]) {
    for ((a, &s), &v) in acc.iter_mut().zip(s).zip(x) {
        *a += s * v;
    }
}

/// Demons per register block of [`sum_rows`].
const BLOCK: usize = 16;

/// `acc[d] = Σ_k m[(base + active[k]) · nd + d]`, summed in the order of
/// `active` from 0 for every demon `d < nd` (the same additions, in the same
/// order, as `fill(0)` followed by one [`add_into`] per row). The demons are
/// taken in blocks of [`BLOCK`] held in registers across all the rows, so
/// each row costs its loads only, not a load and store of `acc` as well
/// (+25% demon-updates/s at 16 demons).
#[inline]
fn sum_rows<T: Real>(m: &[T], base: usize, active: &[usize], nd: usize, acc: &mut [T]) {
    let full = nd - nd % BLOCK;
    let mut c = 0;
    while c < full {
        let mut a = [T::zero(); BLOCK];
        for &i in active {
            let start = (base + i) * nd + c;
            let r = &m[start..start + BLOCK];
            for (x, &v) in a.iter_mut().zip(r) {
                *x += v;
            }
        }
        acc[c..c + BLOCK].copy_from_slice(&a);
        c += BLOCK;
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
/// (the same subtractions as one [`sub_into`] per row). Up to 64 demons `v`
/// is held in registers block by block (+6% at 16 demons); beyond, whole
/// rows at a time stream better (block by block is 14% slower at 1024).
#[inline]
fn sub_rows<T: Real>(m: &mut [T], base: usize, active: &[usize], nd: usize, v: &[T]) {
    if nd > 4 * BLOCK {
        for &i in active {
            sub_into(row_mut(m, base + i, nd), v);
        }
        return;
    }
    let full = nd - nd % BLOCK;
    let mut c = 0;
    while c < full {
        let mut b = [T::zero(); BLOCK];
        b.copy_from_slice(&v[c..c + BLOCK]);
        for &i in active {
            let start = (base + i) * nd + c;
            for (x, &y) in m[start..start + BLOCK].iter_mut().zip(&b) {
                *x -= y;
            }
        }
        c += BLOCK;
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

/// Batched TDC (Greedy-GQ without traces): the reference's arithmetic, one
/// row of demons at a time.
#[derive(Clone, Debug, Default)]
pub(crate) struct TdcBatched<T> {
    pub(crate) cols: Columns<T>,
    s: Scratch<T>,
}

impl<T: Real> TdcBatched<T> {
    pub(crate) fn new(nf: usize, na: usize, real: usize) -> Self {
        let cols = Columns::new(nf, na, real);
        let nd = cols.nd;
        Self {
            cols,
            s: Scratch::new(na, nd),
        }
    }

    /// One TDC step for every demon (`alpha`, `beta` per weight).
    pub(crate) fn update(
        &mut self,
        t: &Transition<'_>,
        alpha: f64,
        beta: f64,
        gamma: f64,
        ties: GreedyTies,
    ) {
        let (alpha, beta, gamma) = (T::of(alpha), T::of(beta), T::of(gamma));
        let (nf, nd) = (self.cols.nf, self.cols.nd);
        let a = t.action;
        let s = &mut self.s;
        let cols = &mut self.cols;
        // Q(s, a) and wᵀφ, in tiling order.
        sum_rows(&cols.theta, a * nf, t.active, nd, &mut s.q_s[..nd]);
        sum_rows(&cols.w, a * nf, t.active, nd, &mut s.w_phi);
        if !t.terminal {
            cols.values_all_actions(t.next_active, &mut s.q_next);
        }
        s.next_values(nd, ties, t.terminal);
        for (((dl, &r), &v), &q) in s
            .delta
            .iter_mut()
            .zip(t.rewards)
            .zip(&s.v_next)
            .zip(&s.q_s[..nd])
        {
            *dl = T::of(r) + gamma * v - q;
        }
        // θ += αδφ
        scale_into(&mut s.step, alpha, &s.delta);
        for &i in t.active {
            add_into(row_mut(&mut cols.theta, a * nf + i, nd), &s.step);
        }
        // θ −= αγ(wᵀφ)φ̄'
        if !t.terminal {
            scale_into(&mut s.step, alpha * gamma, &s.w_phi);
            s.correct(cols, t.next_active);
        }
        // w += βδφ; w −= β(wᵀφ)φ
        scale_into(&mut s.step, beta, &s.delta);
        for &i in t.active {
            add_into(row_mut(&mut cols.w, a * nf + i, nd), &s.step);
        }
        scale_into(&mut s.step, beta, &s.w_phi);
        sub_rows(&mut cols.w, a * nf, t.active, nd, &s.step);
    }
}

/// One entry of the shared trace history.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    /// State-action feature `a · nf + i`.
    j: usize,
    /// The step it was accumulated at.
    t: u64,
    /// The previous step `j` was accumulated at (0: none).
    p: u64,
}

/// Batched Greedy-GQ(λ) with the shared trace history (see the module
/// documentation).
#[derive(Clone, Debug, Default)]
pub(crate) struct GqBatched<T: Real> {
    pub(crate) cols: Columns<T>,
    /// Traces, feature-major.
    e: Vec<T>,
    /// The kept history, oldest first.
    hist: Vec<Entry>,
    /// Per state-action feature: the last step it was accumulated at.
    last_seen: Vec<u64>,
    /// Per demon: the step since which its trace has not been cut.
    cut: Vec<u64>,
    /// `cut − min cut` as a [`Real::Cut`] (exact), for the vectorised mask.
    cut_f: Vec<T::Cut>,
    /// `min_d cut_d` (the history starts there).
    min_cut: u64,
    /// Steps so far (the current step's number once an update starts).
    step: u64,
    /// No step since `start_episode`.
    fresh: bool,
    /// Per demon: the trace factor γλρ.
    factor: Vec<T>,
    /// Per demon: what an active feature adds to the trace (1 or ρ).
    inc: Vec<T>,
    /// Per demon: `wᵀe`.
    w_e: Vec<T>,
    s: Scratch<T>,
}

impl<T: Real> GqBatched<T> {
    pub(crate) fn new(nf: usize, na: usize, real: usize, num_active: usize) -> Self {
        let nw = nf * na;
        let cols = Columns::new(nf, na, real);
        let nd = cols.nd;
        Self {
            cols,
            e: vec![T::zero(); nw * nd],
            hist: Vec::with_capacity((64 * num_active).max(nw)),
            last_seen: vec![0; nw],
            cut: vec![0; nd],
            cut_f: vec![T::Cut::default(); nd],
            min_cut: 0,
            step: 0,
            fresh: true,
            factor: vec![T::zero(); nd],
            inc: vec![T::one(); nd],
            w_e: vec![T::zero(); nd],
            s: Scratch::new(na, nd),
        }
    }

    /// Clears every trace.
    pub(crate) fn start_episode(&mut self) {
        let nd = self.cols.nd;
        for en in &self.hist {
            if en.p < self.min_cut {
                row_mut(&mut self.e, en.j, nd).fill(T::zero());
            }
        }
        self.hist.clear();
        self.fresh = true;
    }

    /// Number of non-zero entries of demon `d`'s trace (entries listed by
    /// the reference's sparse trace).
    pub(crate) fn trace_len(&self, d: usize) -> usize {
        if self.fresh {
            return 0;
        }
        let c = self.cut[d];
        self.hist.iter().filter(|en| en.p < c && c <= en.t).count()
    }

    /// Bytes held by the shared trace history (its capacity).
    pub(crate) fn history_bytes(&self) -> usize {
        self.hist.capacity() * std::mem::size_of::<Entry>()
    }

    /// Demon `d`'s trace, dense, action-major.
    pub(crate) fn trace(&self, d: usize) -> Vec<f64> {
        self.cols.column(&self.e, d)
    }

    /// One Greedy-GQ(λ) step for every demon (`alpha`, `beta` per weight).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update(
        &mut self,
        t: &Transition<'_>,
        alpha: f64,
        beta: f64,
        gamma: f64,
        lambda: f64,
        ties: GreedyTies,
        form: TraceForm,
    ) {
        let (alpha, beta) = (T::of(alpha), T::of(beta));
        let (gamma, lambda) = (T::of(gamma), T::of(lambda));
        let (nf, nd) = (self.cols.nf, self.cols.nd);
        let a = t.action;
        self.step += 1;
        let now = self.step;
        let s = &mut self.s;
        let cols = &mut self.cols;

        // Scalars, all with the old θ and w.
        cols.values_all_actions(t.active, &mut s.q_s);
        if !t.terminal {
            cols.values_all_actions(t.next_active, &mut s.q_next);
        }
        Scratch::greedy_rows(&s.q_s, nd, ties, &mut s.pi_s, &mut s.max, &mut s.k);
        s.next_values(nd, ties, t.terminal);
        let bp = T::of(t.behaviour_prob);
        let q_sa = &s.q_s[a * nd..(a + 1) * nd];
        let pi_a = &s.pi_s[a * nd..(a + 1) * nd];
        for d in 0..nd {
            // Padded columns get reward 0.
            let r = t.rewards.get(d).map_or(T::zero(), |&r| T::of(r));
            s.delta[d] = r + gamma * s.v_next[d] - q_sa[d];
            let rho = pi_a[d] / bp;
            self.factor[d] = gamma * lambda * rho;
            self.inc[d] = match form {
                TraceForm::RhoOnOldTrace => T::one(),
                TraceForm::RhoOnWholeTrace => rho,
            };
        }

        // New cuts, then the history window [min cut, now].
        let was_fresh = self.fresh;
        let old_lo = self.min_cut;
        if self.fresh {
            self.cut.fill(now);
            self.fresh = false;
        } else {
            for (c, &f) in self.cut.iter_mut().zip(&self.factor) {
                if f == T::zero() {
                    *c = now;
                }
            }
        }
        // Padded columns count as cut now: they never hold the window open.
        let real = cols.real;
        self.cut[real..].fill(now);
        let (mut lo, mut hi) = (u64::MAX, 0);
        for &c in &self.cut[..real] {
            lo = lo.min(c);
            hi = hi.max(c);
        }
        // Offsets from `lo`: every step compared with a cut below is in the
        // window `[lo, now]`.
        for (&c, cf) in self.cut.iter().zip(self.cut_f.iter_mut()) {
            *cf = T::cut(c - lo);
        }
        self.min_cut = lo;
        // This step's entries.
        for &i in t.active {
            let j = a * nf + i;
            let p = self.last_seen[j];
            self.last_seen[j] = now;
            self.hist.push(Entry { j, t: now, p });
        }
        // Entries before the new window are dropped. A row none of whose
        // occurrences stays in the window is zero for every demon now (every
        // demon was cut after its last accumulation): clear it.
        let drop = self.hist.partition_point(|en| en.t < lo);
        if drop > 0 {
            if !was_fresh {
                for en in &self.hist[..drop] {
                    if en.p < old_lo && self.last_seen[en.j] < lo {
                        row_mut(&mut self.e, en.j, nd).fill(T::zero());
                    }
                }
            }
            self.hist.drain(..drop);
        }
        let cur = self.hist.len() - t.active.len();

        // wᵀφ with the old w.
        sum_rows(&cols.w, a * nf, t.active, nd, &mut s.w_phi);
        scale_into(&mut s.step, alpha, &s.delta);
        scale_into(&mut s.coef, beta, &s.delta);

        // One pass over the window, in history order. At the first entry of
        // each row (`p < lo`, the union): e ← γλρ e (a zero factor cuts),
        // then e += 1 per occurrence in this step; its wᵀe term (new e, old
        // w) for the demons that hold the entry; and, if the row occurs no
        // later in the window (so no later wᵀe term needs its old w), θ +=
        // αδe and w += βδe right away. Later entries of a row add their wᵀe
        // term for the demons whose trace starts between the previous
        // occurrence and this one.
        self.w_e.fill(T::zero());
        for idx in 0..self.hist.len() {
            let en = self.hist[idx];
            if en.p < lo {
                let last = self.last_seen[en.j];
                let er = row_mut(&mut self.e, en.j, nd);
                for (x, &f) in er.iter_mut().zip(&self.factor) {
                    *x = if f == T::zero() { T::zero() } else { *x * f };
                }
                if last == now {
                    for c in &self.hist[cur..] {
                        if c.j == en.j {
                            match form {
                                TraceForm::RhoOnOldTrace => {
                                    for x in er.iter_mut() {
                                        *x += T::one();
                                    }
                                }
                                TraceForm::RhoOnWholeTrace => add_into(er, &self.inc),
                            }
                        }
                    }
                }
                let er = row(&self.e, en.j, nd);
                let own = last == en.t;
                let wr = row_mut(&mut cols.w, en.j, nd);
                if hi <= en.t {
                    // Every demon's trace holds this entry.
                    if own {
                        let tr = row_mut(&mut cols.theta, en.j, nd);
                        let steps = s.step.iter().zip(&s.coef);
                        let rows = wr.iter_mut().zip(tr.iter_mut()).zip(er);
                        for ((acc, ((w, th), &e)), (&st, &co)) in
                            self.w_e.iter_mut().zip(rows).zip(steps)
                        {
                            *acc += *w * e;
                            *th += st * e;
                            *w += co * e;
                        }
                    } else {
                        for ((acc, &w), &e) in self.w_e.iter_mut().zip(wr.iter()).zip(er) {
                            *acc += w * e;
                        }
                    }
                } else {
                    let t_en = T::cut(en.t - lo);
                    if own {
                        let tr = row_mut(&mut cols.theta, en.j, nd);
                        let steps = s.step.iter().zip(&s.coef).zip(&self.cut_f);
                        let rows = wr.iter_mut().zip(tr.iter_mut()).zip(er);
                        for ((acc, ((w, th), &e)), ((&st, &co), &c)) in
                            self.w_e.iter_mut().zip(rows).zip(steps)
                        {
                            *acc += T::keep_if(*w * e, c <= t_en);
                            *th += st * e;
                            *w += co * e;
                        }
                    } else {
                        for (((acc, &w), &e), &c) in
                            self.w_e.iter_mut().zip(wr.iter()).zip(er).zip(&self.cut_f)
                        {
                            *acc += T::keep_if(w * e, c <= t_en);
                        }
                    }
                }
            } else if en.p < hi {
                // A repeated row: the term of the demons cut in (p, t].
                let wr = row(&cols.w, en.j, nd);
                let er = row(&self.e, en.j, nd);
                let (p, t_en) = (T::cut(en.p - lo), T::cut(en.t - lo));
                // Branch-free select (vectorises): the term, or +0.0,
                // which leaves the sum's bits unchanged.
                for (((acc, &w), &e), &c) in self.w_e.iter_mut().zip(wr).zip(er).zip(&self.cut_f) {
                    *acc += T::keep_if(w * e, (p < c) & (c <= t_en));
                }
            }
        }
        // θ += αδe and w += βδe for the rows that occur again later.
        for en in &self.hist {
            if en.p < lo && self.last_seen[en.j] != en.t {
                let er = row(&self.e, en.j, nd);
                add_scaled(row_mut(&mut cols.theta, en.j, nd), &s.step, er);
                add_scaled(row_mut(&mut cols.w, en.j, nd), &s.coef, er);
            }
        }

        // θ −= αγ(1−λ)(wᵀe)φ̄'.
        if !t.terminal {
            scale_into(&mut s.step, alpha * gamma * (T::one() - lambda), &self.w_e);
            s.correct(cols, t.next_active);
        }

        // w −= β(wᵀφ)φ.
        scale_into(&mut s.step, beta, &s.w_phi);
        sub_rows(&mut cols.w, a * nf, t.active, nd, &s.step);
    }
}
