//! GTD(λ): off-policy prediction of a general value function (GVF) with
//! binary sparse features, eligibility traces, a state-dependent discount
//! (termination) and the importance ratio ρ = π/μ.

/// Off-policy GTD(λ) for the state values of a general value function
/// (Maei 2011, *Gradient Temporal-Difference Learning Algorithms*, PhD
/// thesis, University of Alberta, the GTD(λ) algorithm; its action-value
/// form is GQ(λ), Maei & Sutton 2010, whose update this mirrors), over
/// binary features given as lists of active indices:
///
/// ```text
/// δ_t = C_{t+1} + γ_{t+1} θᵀφ_{t+1} − θᵀφ_t
/// e_t = ρ_t (φ_t + γ_t λ e_{t−1})                    e_{−1} = 0
/// θ  ← θ + α (δ_t e_t − γ_{t+1} (1 − λ) (e_tᵀ w) φ_{t+1})
/// w  ← w + β (δ_t e_t − (wᵀφ_t) φ_t)
/// ```
///
/// with `ρ_t = π(A_t|S_t)/μ(A_t|S_t)` the importance ratio of the action
/// taken, `C_{t+1}` the cumulant, `γ_t = γ(S_t)` the continuation
/// (discount) of the state the trace decays through and `γ_{t+1} = γ(S_{t+1})`
/// that of the next state (`0` and `φ_{t+1} = 0` when `S_{t+1}` is terminal
/// for the environment). ρ multiplies the **whole trace**, as the GTD(λ)
/// and GQ(λ) papers state; dropping it (`ρ = 1` whatever the policies, as
/// RLPark's prediction demon does) learns the behaviour's values instead
/// of the target's: the tests of this module measure both against Monte
/// Carlo returns.
///
/// `δ`, `wᵀφ` and `eᵀw` use the weights before the update. The trace is
/// one value per feature, cleared by [`Self::start_episode`], and the
/// learner keeps the list of its non-zero entries, so a step costs
/// `O(active + non-zero traces)`, not `O(n)` for `n` features (a trace that
/// decays or is cut by `ρ = 0` to exactly zero leaves the list); nothing
/// allocates after [`Self::new`]. Not on any control demon's path.
#[derive(Clone, Debug, PartialEq)]
pub struct GtdLambda {
    theta: Vec<f64>,
    w: Vec<f64>,
    e: Vec<f64>,
    /// The indices `i` with `e[i] ≠ 0` (possibly a few zeros, pruned at the
    /// next decay), each once, in increasing order; capacity `n`, so
    /// inserting never allocates.
    live: Vec<usize>,
    /// `in_live[i]`: whether `i` is in `live`.
    in_live: Vec<bool>,
    /// Step size α of θ (per active feature: divide by the number of active
    /// features for a tile coder).
    pub alpha: f64,
    /// Step size β of w.
    pub beta: f64,
    /// The trace-decay λ ∈ [0, 1].
    pub lambda: f64,
}

impl GtdLambda {
    /// A learner over `n` features with zero weights and traces.
    pub fn new(n: usize, alpha: f64, beta: f64, lambda: f64) -> Self {
        Self {
            theta: vec![0.0; n],
            w: vec![0.0; n],
            e: vec![0.0; n],
            live: Vec::with_capacity(n),
            in_live: vec![false; n],
            alpha,
            beta,
            lambda,
        }
    }

    /// The primary weights θ.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// The secondary weights w.
    pub fn w(&self) -> &[f64] {
        &self.w
    }

    /// The prediction `θᵀφ` for the active features `active` (indices
    /// beyond the learner's size count as 0).
    pub fn value(&self, active: &[usize]) -> f64 {
        active
            .iter()
            .map(|&i| self.theta.get(i).copied().unwrap_or(0.0))
            .sum()
    }

    /// Clears the traces (at every episode start).
    pub fn start_episode(&mut self) {
        for &i in &self.live {
            self.e[i] = 0.0;
            self.in_live[i] = false;
        }
        self.live.clear();
    }

    /// Learns from one transition: active features `active` of `S_t` with
    /// continuation `gamma` (`γ_t`, which decays the previous trace),
    /// importance ratio `rho`, cumulant `cumulant` (`C_{t+1}`), active
    /// features `next_active` of `S_{t+1}` with continuation `gamma_next`
    /// (pass `0` when `S_{t+1}` is terminal; `next_active` is then ignored).
    /// Indices beyond the learner's size are ignored.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        active: &[usize],
        gamma: f64,
        rho: f64,
        cumulant: f64,
        next_active: &[usize],
        gamma_next: f64,
    ) {
        let n = self.theta.len();
        let v = self.value(active);
        let v_next = if gamma_next == 0.0 {
            0.0
        } else {
            self.value(next_active)
        };
        let delta = cumulant + gamma_next * v_next - v;
        let decay = gamma * self.lambda;
        // Decay the non-zero traces; those that reach zero leave the list,
        // which stays in increasing index order, so that every sum below
        // adds the same terms in the same order as over all n features
        // (the zeros it skips add nothing): the results are those of the
        // dense loops bit for bit.
        let mut keep = 0;
        for k in 0..self.live.len() {
            let i = self.live[k];
            self.e[i] *= decay;
            if self.e[i] == 0.0 {
                self.in_live[i] = false;
            } else {
                self.live[keep] = i;
                keep += 1;
            }
        }
        self.live.truncate(keep);
        for &i in active.iter().filter(|&&i| i < n) {
            self.e[i] += 1.0;
            if !self.in_live[i] {
                self.in_live[i] = true;
                // at most n distinct indices: within the capacity
                let at = self.live.partition_point(|&j| j < i);
                self.live.insert(at, i);
            }
        }
        let mut e_w = 0.0;
        for &i in &self.live {
            self.e[i] *= rho;
            e_w += self.e[i] * self.w[i];
        }
        let w_phi: f64 = active.iter().filter(|&&i| i < n).map(|&i| self.w[i]).sum();
        let (a, b) = (self.alpha, self.beta);
        // θ and w move only where the trace is non-zero.
        for &i in &self.live {
            let e = self.e[i];
            self.theta[i] += a * delta * e;
            self.w[i] += b * delta * e;
        }
        if gamma_next != 0.0 {
            let corr = a * gamma_next * (1.0 - self.lambda) * e_w;
            for &i in next_active.iter().filter(|&&i| i < n) {
                self.theta[i] -= corr;
            }
        }
        for &i in active.iter().filter(|&&i| i < n) {
            self.w[i] -= b * w_phi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{run_rng, Pcg64, Stream};
    use rand::RngExt;

    /// A five-state random walk: states 0..5, start in the middle, actions
    /// left (0) and right (1) move one state; leaving on the left or the
    /// right ends the episode, with reward 1 on the right only.
    const N: usize = 5;

    fn step(s: usize, a: usize) -> (Option<usize>, f64) {
        match (s, a) {
            (0, 0) => (None, 0.0),
            (s, 0) => (Some(s - 1), 0.0),
            (s, _) if s + 1 == N => (None, 1.0),
            (s, _) => (Some(s + 1), 0.0),
        }
    }

    /// The GVF of the tests: cumulant = reward + `bonus` on entering state 3,
    /// continuation `gamma` everywhere except `gamma_at_3` in state 3 (a
    /// state-dependent termination when 0).
    #[derive(Clone, Copy)]
    struct Gvf {
        gamma: f64,
        gamma_at_3: f64,
        bonus: f64,
    }

    impl Gvf {
        fn continuation(&self, s: Option<usize>) -> f64 {
            match s {
                None => 0.0,
                Some(3) => self.gamma_at_3,
                Some(_) => self.gamma,
            }
        }
        fn cumulant(&self, reward: f64, next: Option<usize>) -> f64 {
            reward + if next == Some(3) { self.bonus } else { 0.0 }
        }
    }

    fn draw(p_right: f64, rng: &mut Pcg64) -> usize {
        usize::from(rng.random_range(0.0..1.0) < p_right)
    }

    /// Monte Carlo ground truth: the mean return `Σ_k (Π_{j≤k} γ_j) C_k` of
    /// the target policy from every state, over `episodes` episodes each.
    fn monte_carlo(gvf: Gvf, p_right: f64, episodes: usize, rng: &mut Pcg64) -> [f64; N] {
        let mut v = [0.0; N];
        for (s0, slot) in v.iter_mut().enumerate() {
            let mut total = 0.0;
            for _ in 0..episodes {
                let (mut s, mut discount, mut ret) = (s0, 1.0, 0.0);
                loop {
                    let (next, r) = step(s, draw(p_right, rng));
                    ret += discount * gvf.cumulant(r, next);
                    discount *= gvf.continuation(next);
                    match next {
                        Some(n) if discount > 0.0 => s = n,
                        _ => break,
                    }
                }
                total += ret;
            }
            *slot = total / episodes as f64;
        }
        v
    }

    /// GTD(λ) with tabular features learning the GVF of the target policy
    /// (`P(right) = target`) from the behaviour's stream
    /// (`P(right) = behaviour`), starting in a uniformly random state, for
    /// `steps` steps with α decaying as `α₀ / (1 + t/τ)` (τ = 2000: α ends
    /// near 5·10⁻⁴); returns θ.
    fn learn(
        gvf: Gvf,
        target: f64,
        behaviour: f64,
        lambda: f64,
        drop_rho: bool,
        steps: usize,
    ) -> [f64; N] {
        let mut rng = run_rng(11, 0, Stream::Behaviour);
        let mut gtd = GtdLambda::new(N, 0.0, 0.0, lambda);
        let mut s = rng.random_range(0..N);
        gtd.start_episode();
        for t in 0..steps {
            let decay = 1.0 / (1.0 + t as f64 / 2_000.0);
            gtd.alpha = 0.1 * decay;
            gtd.beta = 0.05 * decay;
            let a = draw(behaviour, &mut rng);
            let pi = if a == 1 { target } else { 1.0 - target };
            let mu = if a == 1 { behaviour } else { 1.0 - behaviour };
            let rho = if drop_rho { 1.0 } else { pi / mu };
            let (next, r) = step(s, a);
            // The trace decays through S_t with γ(S_t): at an episode start
            // the trace was cleared, so its value does not matter there.
            let gamma_now = gvf.continuation(Some(s));
            let gamma_next = gvf.continuation(next);
            let next_active = [next.unwrap_or(0)];
            gtd.update(
                &[s],
                gamma_now,
                rho,
                gvf.cumulant(r, next),
                &next_active,
                gamma_next,
            );
            match next {
                Some(n) => s = n,
                None => {
                    s = rng.random_range(0..N);
                    gtd.start_episode();
                }
            }
        }
        let mut v = [0.0; N];
        for (i, slot) in v.iter_mut().enumerate() {
            *slot = gtd.value(&[i]);
        }
        v
    }

    fn max_error(a: &[f64; N], b: &[f64; N]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// Tolerance of the learned predictions against Monte Carlo: the Monte
    /// Carlo means have a standard error below 0.005 (20 000 returns in
    /// [0, 2]), the rest is the learner's own noise after 400 000 steps.
    const TOL: f64 = 0.04;

    const GVFS: [Gvf; 2] = [
        // The discounted return of reaching the right end.
        Gvf {
            gamma: 0.9,
            gamma_at_3: 0.9,
            bonus: 0.0,
        },
        // A state-dependent termination: it ends on entering state 3,
        // which pays 1 (the discounted probability of reaching state 3 or
        // the right end first).
        Gvf {
            gamma: 0.95,
            gamma_at_3: 0.0,
            bonus: 1.0,
        },
    ];

    #[test]
    fn on_policy_predictions_match_monte_carlo() {
        let mut rng = run_rng(3, 0, Stream::Evaluation);
        for gvf in GVFS {
            let mc = monte_carlo(gvf, 0.5, 20_000, &mut rng);
            for lambda in [0.0, 0.7] {
                let v = learn(gvf, 0.5, 0.5, lambda, false, 400_000);
                let err = max_error(&v, &mc);
                assert!(err < TOL, "λ = {lambda}: {v:?} vs MC {mc:?} (error {err})");
            }
        }
    }

    #[test]
    fn off_policy_predictions_match_monte_carlo_and_dropping_rho_is_biased() {
        // Behaviour: uniform; target: right with probability 0.8 (ρ = 1.6 or
        // 0.4). The ρ-dropping learner predicts the behaviour's GVF instead.
        let mut rng = run_rng(4, 0, Stream::Evaluation);
        for gvf in GVFS {
            let mc = monte_carlo(gvf, 0.8, 20_000, &mut rng);
            let mc_behaviour = monte_carlo(gvf, 0.5, 20_000, &mut rng);
            for lambda in [0.0, 0.7] {
                let v = learn(gvf, 0.8, 0.5, lambda, false, 400_000);
                let err = max_error(&v, &mc);
                assert!(err < TOL, "λ = {lambda}: {v:?} vs MC {mc:?} (error {err})");
                let dropped = learn(gvf, 0.8, 0.5, lambda, true, 400_000);
                let bias = max_error(&dropped, &mc);
                assert!(
                    bias > 5.0 * TOL,
                    "λ = {lambda}: without ρ {dropped:?} should miss MC {mc:?}"
                );
                // ... and it is biased towards the behaviour's values.
                assert!(
                    max_error(&dropped, &mc_behaviour) < TOL,
                    "{dropped:?} vs {mc_behaviour:?}"
                );
            }
        }
    }

    /// The update with dense loops over every feature, as this learner
    /// computed it before it kept a list of its non-zero traces (test only).
    #[allow(clippy::too_many_arguments)]
    fn dense_step(
        g: &mut (Vec<f64>, Vec<f64>, Vec<f64>),
        (alpha, beta, lambda): (f64, f64, f64),
        active: &[usize],
        gamma: f64,
        rho: f64,
        cumulant: f64,
        next_active: &[usize],
        gamma_next: f64,
    ) {
        let (theta, w, e) = g;
        let value = |t: &[f64], x: &[usize]| x.iter().map(|&i| t[i]).sum::<f64>();
        let v = value(theta, active);
        let v_next = if gamma_next == 0.0 {
            0.0
        } else {
            value(theta, next_active)
        };
        let delta = cumulant + gamma_next * v_next - v;
        for x in e.iter_mut() {
            *x *= gamma * lambda;
        }
        for &i in active {
            e[i] += 1.0;
        }
        let mut e_w = 0.0;
        for (x, wi) in e.iter_mut().zip(w.iter()) {
            *x *= rho;
            e_w += *x * wi;
        }
        let w_phi: f64 = active.iter().map(|&i| w[i]).sum();
        for ((t, wi), &x) in theta.iter_mut().zip(w.iter_mut()).zip(e.iter()) {
            *t += alpha * delta * x;
            *wi += beta * delta * x;
        }
        if gamma_next != 0.0 {
            let corr = alpha * gamma_next * (1.0 - lambda) * e_w;
            for &i in next_active {
                theta[i] -= corr;
            }
        }
        for &i in active {
            w[i] -= beta * w_phi;
        }
    }

    #[test]
    fn sparse_traces_give_the_dense_equations() {
        // Random transitions over 12 features (2 active), random ρ with
        // zeros (cut traces), γ = 0 states, episode starts: the learner
        // with its list of non-zero traces against dense loops over every
        // feature, bit for bit.
        let (n, params) = (12, (0.1, 0.05, 0.8));
        let mut g = GtdLambda::new(n, params.0, params.1, params.2);
        let mut dense = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut rng = run_rng(4, 0, Stream::Behaviour);
        let features = |rng: &mut Pcg64| {
            // two tilings: the second's tile after the first's, as a tile coder orders them
            let a = rng.random_range(0..n / 2);
            [a, n / 2 + rng.random_range(0..n / 2)]
        };
        let mut x = features(&mut rng);
        let mut gamma = 0.9;
        for t in 0..3000 {
            if t % 97 == 0 {
                g.start_episode();
                dense.2.iter_mut().for_each(|e| *e = 0.0);
            }
            let next = features(&mut rng);
            let rho = [0.0, 0.5, 1.0, 2.0][rng.random_range(0..4)];
            let gamma_next = if rng.random_range(0..10) == 0 {
                0.0
            } else {
                0.9
            };
            let c = rng.random_range(-1.0..1.0);
            g.update(&x, gamma, rho, c, &next, gamma_next);
            dense_step(&mut dense, params, &x, gamma, rho, c, &next, gamma_next);
            x = next;
            gamma = gamma_next;
        }
        for (a, b) in g
            .theta()
            .iter()
            .zip(&dense.0)
            .chain(g.w().iter().zip(&dense.1))
        {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
        }
        assert!(g.theta().iter().any(|&t| t.abs() > 0.01));
        assert!(g.live.len() <= n);
    }

    #[test]
    fn one_step_by_hand() {
        // Two features; from φ = e₀ to φ' = e₁, ρ = 2, C = 1, γ = γ' = 0.5,
        // λ = 0.5, θ = w = e = 0 at first: δ = 1, e = ρφ = (2, 0),
        // θ += α δ e = (0.2, 0) (w = 0, no correction), w += β δ e − 0 = (0.1, 0).
        let mut g = GtdLambda::new(2, 0.1, 0.05, 0.5);
        g.update(&[0], 0.5, 2.0, 1.0, &[1], 0.5);
        assert_eq!(g.theta(), &[0.2, 0.0]);
        assert_eq!(g.w(), &[0.1, 0.0]);
        // Second step from e₁ back to e₀, ρ = 1, C = 0: δ = 0 + 0.5·0.2 − 0 = 0.1;
        // e = (γλ·2, 1) = (0.5, 1); eᵀw = 0.05; wᵀφ = 0;
        // θ = (0.2 + 0.1·0.1·0.5 − 0.1·0.5·0.5·0.05, 0 + 0.1·0.1·1)
        // w = (0.1 + 0.05·0.1·0.5, 0.05·0.1·1 − 0)
        g.update(&[1], 0.5, 1.0, 0.0, &[0], 0.5);
        let want_theta = [0.2 + 0.005 - 0.00125, 0.01];
        let want_w = [0.1 + 0.0025, 0.005];
        for (x, y) in g
            .theta()
            .iter()
            .zip(&want_theta)
            .chain(g.w().iter().zip(&want_w))
        {
            assert!((x - y).abs() < 1e-15, "{:?} {:?}", g.theta(), g.w());
        }
    }
}
