//! [`BatchedGq`]: Greedy-GQ(λ) on feature-major weights with a shared
//! trace history.

use super::{add_into, row, row_mut, scale_into, sub_rows, sum_rows, Columns, Real, Scratch};
use crate::learner::{LearnerShape, OffPolicyLearner, Params, TraceForm, Transition};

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

/// Batched Greedy-GQ(λ) with the shared trace history: the reference's
/// arithmetic ([`PerDemonGq`](crate::learner::PerDemonGq)) on feature-major
/// weights, bit-identical in f64. Built by
/// [`GqLambda`](crate::learner::GqLambda) with `layout = "batched"` (the
/// default); see the [module documentation](super) for the layout and the
/// trace history.
#[derive(Clone, Debug)]
pub struct BatchedGq<T: Real> {
    p: Params,
    shape: LearnerShape,
    cols: Columns<T>,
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

impl<T: Real> BatchedGq<T> {
    pub(crate) fn new(p: Params, shape: LearnerShape) -> Self {
        let (nf, na) = (shape.num_features, shape.num_actions);
        let nw = nf * na;
        let cols = Columns::new(nf, na, shape.num_demons);
        let nd = cols.nd;
        let num_active = shape.num_active;
        Self {
            p,
            shape,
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

    /// Number of non-zero entries of demon `d`'s trace (entries listed by
    /// the reference's sparse trace).
    pub fn trace_len(&self, d: usize) -> usize {
        if self.fresh {
            return 0;
        }
        let c = self.cut[d];
        self.hist.iter().filter(|en| en.p < c && c <= en.t).count()
    }

    /// The shared trace history of the last update: `(rows, repeats)`, the
    /// distinct trace rows it decayed and updated (the union of every
    /// demon's trace, this step's features included) and the later
    /// entries of those rows it read again for `wᵀe`. What a step moves
    /// grows with both (the roofline of `horde bench`, docs/performance.md).
    pub fn history_rows(&self) -> (usize, usize) {
        let lo = self.min_cut;
        let rows = self.hist.iter().filter(|en| en.p < lo).count();
        (rows, self.hist.len() - rows)
    }

    /// Bytes held by the shared trace history (its capacity).
    fn history_bytes(&self) -> usize {
        self.hist.capacity() * std::mem::size_of::<Entry>()
    }

    /// Sets the per-weight step sizes α and β (annealing in tests).
    #[cfg(test)]
    pub(crate) fn set_steps(&mut self, alpha: f64, beta: f64) {
        self.p.alpha = alpha;
        self.p.beta = beta;
    }

    /// Demon `d`'s trace, dense, action-major.
    pub fn trace(&self, d: usize) -> Vec<f64> {
        self.cols.column(&self.e, d)
    }
}

impl<T: Real> OffPolicyLearner for BatchedGq<T> {
    super::column_reads!();

    /// Clears every trace.
    fn start_episode(&mut self) {
        let nd = self.cols.nd;
        for en in &self.hist {
            if en.p < self.min_cut {
                row_mut(&mut self.e, en.j, nd).fill(T::zero());
            }
        }
        self.hist.clear();
        self.fresh = true;
    }

    /// One Greedy-GQ(λ) step for every demon.
    fn update(&mut self, t: &Transition<'_>) {
        let Params {
            alpha,
            beta,
            gamma,
            lambda,
            ties,
            form,
        } = self.p;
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
                        // αδ and βδ from δ in registers (the same products
                        // as `s.step` and `s.coef`): one load instead of two.
                        let tr = row_mut(&mut cols.theta, en.j, nd);
                        let rows = wr.iter_mut().zip(tr.iter_mut()).zip(er);
                        for ((acc, ((w, th), &e)), &d) in
                            self.w_e.iter_mut().zip(rows).zip(&s.delta)
                        {
                            *acc += *w * e;
                            *th += (alpha * d) * e;
                            *w += (beta * d) * e;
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
                        let steps = s.delta.iter().zip(&self.cut_f);
                        let rows = wr.iter_mut().zip(tr.iter_mut()).zip(er);
                        for ((acc, ((w, th), &e)), (&d, &c)) in
                            self.w_e.iter_mut().zip(rows).zip(steps)
                        {
                            *acc += T::keep_if(*w * e, c <= t_en);
                            *th += (alpha * d) * e;
                            *w += (beta * d) * e;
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
                // One pass over e and δ for both updates.
                let er = row(&self.e, en.j, nd);
                let tr = row_mut(&mut cols.theta, en.j, nd);
                let wr = row_mut(&mut cols.w, en.j, nd);
                for (((th, w), &e), &d) in tr.iter_mut().zip(wr.iter_mut()).zip(er).zip(&s.delta) {
                    *th += (alpha * d) * e;
                    *w += (beta * d) * e;
                }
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

    fn state_bytes_per_demon(&self) -> usize {
        // θ, w, e per weight, plus the shared `last_seen` (one u64 per
        // weight) and history, split over the demons.
        let nw = self.shape.num_weights();
        let shared = (nw * 8 + self.history_bytes()) / self.cols.real.max(1);
        3 * nw * std::mem::size_of::<T>() + shared
    }
}
