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

/// One feature-major row: `v[j · nd .. (j + 1) · nd]`.
#[inline(always)]
fn row(v: &[f64], j: usize, nd: usize) -> &[f64] {
    &v[j * nd..(j + 1) * nd]
}

/// One mutable feature-major row.
#[inline(always)]
fn row_mut(v: &mut [f64], j: usize, nd: usize) -> &mut [f64] {
    &mut v[j * nd..(j + 1) * nd]
}

/// `acc[d] += x[d]`.
#[inline(always)]
fn add_into(acc: &mut [f64], x: &[f64]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a += v;
    }
}

/// `acc[d] -= x[d]`.
#[inline(always)]
fn sub_into(acc: &mut [f64], x: &[f64]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a -= v;
    }
}

/// `acc[d] += s[d] · x[d]`.
#[inline(always)]
fn add_scaled(acc: &mut [f64], s: &[f64], x: &[f64]) {
    for ((a, &s), &v) in acc.iter_mut().zip(s).zip(x) {
        *a += s * v;
    }
}

/// Feature-major primary and secondary weights of every demon.
#[derive(Clone, Debug, Default)]
pub(crate) struct Columns {
    /// State features per action block.
    pub(crate) nf: usize,
    /// Actions.
    pub(crate) na: usize,
    /// Demons (the row length).
    pub(crate) nd: usize,
    /// θ, `(num_actions · num_features) × num_demons`.
    pub(crate) theta: Vec<f64>,
    /// w, same layout.
    pub(crate) w: Vec<f64>,
}

impl Columns {
    fn new(nf: usize, na: usize, nd: usize) -> Self {
        Self {
            nf,
            na,
            nd,
            theta: vec![0.0; nf * na * nd],
            w: vec![0.0; nf * na * nd],
        }
    }

    /// Demon `d`'s column of `v`, action-major (`[a · nf + i]`).
    pub(crate) fn column(&self, v: &[f64], d: usize) -> Vec<f64> {
        (0..self.nf * self.na).map(|j| v[j * self.nd + d]).collect()
    }

    /// `Q_d(s, b)` for one demon: `out[b]`, summed in the order of `active`.
    pub(crate) fn q_values(&self, d: usize, active: &[usize], out: &mut [f64]) {
        let nd = self.nd;
        for (b, q) in out.iter_mut().enumerate() {
            let base = b * self.nf;
            let mut sum = 0.0;
            for &i in active {
                sum += self.theta[(base + i) * nd + d];
            }
            *q = sum;
        }
    }

    /// Every demon's `Q(s, ·)`, demon-major (`out[d · na + b]`).
    pub(crate) fn q_all(&self, active: &[usize], out: &mut [f64]) {
        let (nd, na) = (self.nd, self.na);
        for b in 0..na {
            for d in 0..nd {
                out[d * na + b] = 0.0;
            }
            for &i in active {
                let r = row(&self.theta, b * self.nf + i, nd);
                for (d, &v) in r.iter().enumerate() {
                    out[d * na + b] += v;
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
                    out[m * na + b] += r[d];
                }
            }
        }
    }

    /// `q[b · nd + d] = Σ_k θ[(b · nf + active[k]), d]` for every action
    /// (summed in the order of `active`, from 0).
    #[inline]
    fn values_all_actions(&self, active: &[usize], q: &mut [f64]) {
        let nd = self.nd;
        for b in 0..self.na {
            let acc = &mut q[b * nd..(b + 1) * nd];
            acc.fill(0.0);
            for &i in active {
                add_into(acc, row(&self.theta, b * self.nf + i, nd));
            }
        }
    }
}

/// Per-demon scratch shared by both batched learners.
#[derive(Clone, Debug, Default)]
struct Scratch {
    /// `Q(s, b)` per demon, action-major (`[b · nd + d]`).
    q_s: Vec<f64>,
    /// `Q(s', b)`, same layout.
    q_next: Vec<f64>,
    /// `π_d(b|s')`, same layout.
    pi_next: Vec<f64>,
    /// `π_d(b|s)`, same layout.
    pi_s: Vec<f64>,
    /// Per demon: the maximum action value (greedy scratch).
    max: Vec<f64>,
    /// Per demon: `1/k` or a found-flag (greedy scratch).
    k: Vec<f64>,
    /// Per demon: the greedy value of `s'`.
    v_next: Vec<f64>,
    /// Per demon: δ.
    delta: Vec<f64>,
    /// Per demon: a scaled step (αδ, βδ, …), reused.
    step: Vec<f64>,
    /// Per demon: a correction coefficient, reused.
    coef: Vec<f64>,
    /// Per demon: `wᵀφ`.
    w_phi: Vec<f64>,
}

impl Scratch {
    fn new(na: usize, nd: usize) -> Self {
        Self {
            q_s: vec![0.0; na * nd],
            q_next: vec![0.0; na * nd],
            pi_next: vec![0.0; na * nd],
            pi_s: vec![0.0; na * nd],
            max: vec![0.0; nd],
            k: vec![0.0; nd],
            v_next: vec![0.0; nd],
            delta: vec![0.0; nd],
            step: vec![0.0; nd],
            coef: vec![0.0; nd],
            w_phi: vec![0.0; nd],
        }
    }

    /// `greedy_policy` for every demon at once: `pi[b · nd + d]` from
    /// `q[b · nd + d]`, in passes over rows of demons (vectorised). Equal to
    /// [`super::greedy_policy`] for every finite `Q` (and for any `Q` that is not
    /// NaN for every action).
    #[inline]
    fn greedy_rows(
        q: &[f64],
        nd: usize,
        ties: GreedyTies,
        pi: &mut [f64],
        max: &mut [f64],
        k: &mut [f64],
    ) {
        let na = q.len() / nd.max(1);
        max.fill(f64::NEG_INFINITY);
        for b in 0..na {
            for (m, &v) in max.iter_mut().zip(&q[b * nd..(b + 1) * nd]) {
                *m = if v > *m { v } else { *m };
            }
        }
        k.fill(0.0);
        match ties {
            GreedyTies::Uniform => {
                for b in 0..na {
                    let qb = &q[b * nd..(b + 1) * nd];
                    for ((c, &v), &m) in k.iter_mut().zip(qb).zip(max.iter()) {
                        *c += if v == m { 1.0 } else { 0.0 };
                    }
                }
                for c in k.iter_mut() {
                    *c = 1.0 / *c;
                }
                for b in 0..na {
                    let qb = &q[b * nd..(b + 1) * nd];
                    let pb = &mut pi[b * nd..(b + 1) * nd];
                    for (((p, &v), &m), &c) in pb.iter_mut().zip(qb).zip(max.iter()).zip(k.iter()) {
                        *p = if v == m { c } else { 0.0 };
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
                        let is = (v == m) & (*f == 0.0);
                        *p = if is { 1.0 } else { 0.0 };
                        *f = if is { 1.0 } else { *f };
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
        self.v_next.fill(0.0);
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
                *v += if p > 0.0 { p * q } else { 0.0 };
            }
        }
    }

    /// `θ[(b · nf + i), d] −= corr_d · π_d(b|s')` over `next_active`, action
    /// by action, skipping demons (and whole actions) where `π_d(b|s') = 0`
    /// as the reference does. `self.step` holds `corr_d`.
    fn correct(&mut self, cols: &mut Columns, next_active: &[usize]) {
        let nd = cols.nd;
        for b in 0..cols.na {
            let pi = &self.pi_next[b * nd..(b + 1) * nd];
            let mut any = false;
            for ((c, &p), &corr) in self.coef.iter_mut().zip(pi).zip(&self.step) {
                *c = if p > 0.0 { corr * p } else { 0.0 };
                any |= p > 0.0;
            }
            if !any {
                continue;
            }
            for &i in next_active {
                sub_into(row_mut(&mut cols.theta, b * cols.nf + i, nd), &self.coef);
            }
        }
    }
}

/// Batched TDC (Greedy-GQ without traces): the reference's arithmetic, one
/// row of demons at a time.
#[derive(Clone, Debug, Default)]
pub(crate) struct TdcBatched {
    pub(crate) cols: Columns,
    s: Scratch,
}

impl TdcBatched {
    pub(crate) fn new(nf: usize, na: usize, nd: usize) -> Self {
        Self {
            cols: Columns::new(nf, na, nd),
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
        let (nf, nd) = (self.cols.nf, self.cols.nd);
        let a = t.action;
        let s = &mut self.s;
        let cols = &mut self.cols;
        // Q(s, a) and wᵀφ, in tiling order.
        let q_sa = &mut s.q_s[..nd];
        q_sa.fill(0.0);
        s.w_phi.fill(0.0);
        for &i in t.active {
            add_into(q_sa, row(&cols.theta, a * nf + i, nd));
            add_into(&mut s.w_phi, row(&cols.w, a * nf + i, nd));
        }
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
            *dl = r + gamma * v - q;
        }
        // θ += αδφ
        for (st, &dl) in s.step.iter_mut().zip(&s.delta) {
            *st = alpha * dl;
        }
        for &i in t.active {
            add_into(row_mut(&mut cols.theta, a * nf + i, nd), &s.step);
        }
        // θ −= αγ(wᵀφ)φ̄'
        if !t.terminal {
            for (st, &wp) in s.step.iter_mut().zip(&s.w_phi) {
                *st = alpha * gamma * wp;
            }
            s.correct(cols, t.next_active);
        }
        // w += βδφ; w −= β(wᵀφ)φ
        for (st, &dl) in s.step.iter_mut().zip(&s.delta) {
            *st = beta * dl;
        }
        for &i in t.active {
            add_into(row_mut(&mut cols.w, a * nf + i, nd), &s.step);
        }
        for (st, &wp) in s.step.iter_mut().zip(&s.w_phi) {
            *st = beta * wp;
        }
        for &i in t.active {
            sub_into(row_mut(&mut cols.w, a * nf + i, nd), &s.step);
        }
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
pub(crate) struct GqBatched {
    pub(crate) cols: Columns,
    /// Traces, feature-major.
    e: Vec<f64>,
    /// The kept history, oldest first.
    hist: Vec<Entry>,
    /// Per state-action feature: the last step it was accumulated at.
    last_seen: Vec<u64>,
    /// Per demon: the step since which its trace has not been cut.
    cut: Vec<u64>,
    /// `cut` as f64 (exact below 2⁵³ steps), for the vectorised mask.
    cut_f: Vec<f64>,
    /// `min_d cut_d` (the history starts there).
    min_cut: u64,
    /// `max_d cut_d`.
    max_cut: u64,
    /// Steps so far (the current step's number once an update starts).
    step: u64,
    /// No step since `start_episode`.
    fresh: bool,
    /// Per demon: the trace factor γλρ.
    factor: Vec<f64>,
    /// Per demon: what an active feature adds to the trace (1 or ρ).
    inc: Vec<f64>,
    /// Per demon: `wᵀe`.
    w_e: Vec<f64>,
    s: Scratch,
}

impl GqBatched {
    pub(crate) fn new(nf: usize, na: usize, nd: usize, num_active: usize) -> Self {
        let nw = nf * na;
        Self {
            cols: Columns::new(nf, na, nd),
            e: vec![0.0; nw * nd],
            hist: Vec::with_capacity((64 * num_active).max(nw)),
            last_seen: vec![0; nw],
            cut: vec![0; nd],
            cut_f: vec![0.0; nd],
            min_cut: 0,
            max_cut: 0,
            step: 0,
            fresh: true,
            factor: vec![0.0; nd],
            inc: vec![1.0; nd],
            w_e: vec![0.0; nd],
            s: Scratch::new(na, nd),
        }
    }

    /// Clears every trace.
    pub(crate) fn start_episode(&mut self) {
        let nd = self.cols.nd;
        for en in &self.hist {
            if en.p < self.min_cut {
                row_mut(&mut self.e, en.j, nd).fill(0.0);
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
        let bp = t.behaviour_prob;
        let q_sa = &s.q_s[a * nd..(a + 1) * nd];
        let pi_a = &s.pi_s[a * nd..(a + 1) * nd];
        for d in 0..nd {
            s.delta[d] = t.rewards[d] + gamma * s.v_next[d] - q_sa[d];
            let rho = pi_a[d] / bp;
            self.factor[d] = gamma * lambda * rho;
            self.inc[d] = form.increment(rho);
        }

        // New cuts, then the history window [min cut, now].
        let was_fresh = self.fresh;
        let old_lo = self.min_cut;
        if self.fresh {
            self.cut.fill(now);
            self.fresh = false;
        } else {
            for (c, &f) in self.cut.iter_mut().zip(&self.factor) {
                if f == 0.0 {
                    *c = now;
                }
            }
        }
        let (mut lo, mut hi) = (u64::MAX, 0);
        for (&c, cf) in self.cut.iter().zip(self.cut_f.iter_mut()) {
            lo = lo.min(c);
            hi = hi.max(c);
            *cf = c as f64;
        }
        self.min_cut = lo;
        self.max_cut = hi;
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
                        row_mut(&mut self.e, en.j, nd).fill(0.0);
                    }
                }
            }
            self.hist.drain(..drop);
        }
        let cur = self.hist.len() - t.active.len();

        // wᵀφ with the old w.
        s.w_phi.fill(0.0);
        for &i in t.active {
            add_into(&mut s.w_phi, row(&cols.w, a * nf + i, nd));
        }
        for (st, &dl) in s.step.iter_mut().zip(&s.delta) {
            *st = alpha * dl;
        }
        for (st, &dl) in s.coef.iter_mut().zip(&s.delta) {
            *st = beta * dl;
        }

        // One pass over the window, in history order. At the first entry of
        // each row (`p < lo`, the union): e ← γλρ e (a zero factor cuts),
        // then e += 1 per occurrence in this step; its wᵀe term (new e, old
        // w) for the demons that hold the entry; and, if the row occurs no
        // later in the window (so no later wᵀe term needs its old w), θ +=
        // αδe and w += βδe right away. Later entries of a row add their wᵀe
        // term for the demons whose trace starts between the previous
        // occurrence and this one.
        self.w_e.fill(0.0);
        for idx in 0..self.hist.len() {
            let en = self.hist[idx];
            if en.p < lo {
                let last = self.last_seen[en.j];
                let er = row_mut(&mut self.e, en.j, nd);
                for (x, &f) in er.iter_mut().zip(&self.factor) {
                    *x = if f == 0.0 { 0.0 } else { *x * f };
                }
                if last == now {
                    for c in &self.hist[cur..] {
                        if c.j == en.j {
                            match form {
                                TraceForm::RhoOnOldTrace => {
                                    for x in er.iter_mut() {
                                        *x += 1.0;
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
                    let t_en = en.t as f64;
                    if own {
                        let tr = row_mut(&mut cols.theta, en.j, nd);
                        let steps = s.step.iter().zip(&s.coef).zip(&self.cut_f);
                        let rows = wr.iter_mut().zip(tr.iter_mut()).zip(er);
                        for ((acc, ((w, th), &e)), ((&st, &co), &c)) in
                            self.w_e.iter_mut().zip(rows).zip(steps)
                        {
                            let keep = u64::from(c <= t_en).wrapping_neg();
                            *acc += f64::from_bits((*w * e).to_bits() & keep);
                            *th += st * e;
                            *w += co * e;
                        }
                    } else {
                        for (((acc, &w), &e), &c) in
                            self.w_e.iter_mut().zip(wr.iter()).zip(er).zip(&self.cut_f)
                        {
                            let keep = u64::from(c <= t_en).wrapping_neg();
                            *acc += f64::from_bits((w * e).to_bits() & keep);
                        }
                    }
                }
            } else if en.p < hi {
                // A repeated row: the term of the demons cut in (p, t].
                let wr = row(&cols.w, en.j, nd);
                let er = row(&self.e, en.j, nd);
                let (p, t_en) = (en.p as f64, en.t as f64);
                // Branch-free select (vectorises): the term, or +0.0,
                // which leaves the sum's bits unchanged.
                for (((acc, &w), &e), &c) in self.w_e.iter_mut().zip(wr).zip(er).zip(&self.cut_f) {
                    let keep = u64::from((p < c) & (c <= t_en)).wrapping_neg();
                    *acc += f64::from_bits((w * e).to_bits() & keep);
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
            for (st, &we) in s.step.iter_mut().zip(&self.w_e) {
                *st = alpha * gamma * (1.0 - lambda) * we;
            }
            s.correct(cols, t.next_active);
        }

        // w −= β(wᵀφ)φ.
        for (st, &wp) in s.step.iter_mut().zip(&s.w_phi) {
            *st = beta * wp;
        }
        for &i in t.active {
            sub_into(row_mut(&mut cols.w, a * nf + i, nd), &s.step);
        }
    }
}
