//! The Horde: many demons learning from one stream of experience.
//!
//! Per step, everything that does not depend on the demon is computed once:
//! the features of `s'`, each potential's `Φ(s')`, the behaviour
//! probability. Only the reward differs per demon:
//! `r_d = r + c_d·(γΦ_d(s') − Φ_d(s))` (with `Φ(terminal) = 0` by default).
//! The learner then updates every demon in one call.

use crate::error::FeatureError;
use crate::features::FeatureMap;
use crate::learner::{LearnerShape, OffPolicyLearner, Transition};
use crate::potential::{shaping, Potential, TerminalPotential};
use crate::voting::{argmax_random_ties, vote, VotingRule};
use rand::Rng;

/// One demon: which potential shapes its reward (none for the base
/// learner) and at what scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Demon {
    /// Unique name.
    pub name: String,
    /// Index into the Horde's potentials, or `None` for the unshaped learner.
    pub potential: Option<usize>,
    /// The scale `c`.
    pub scale: f64,
}

/// An ensemble: a voting rule over a subset of the demons.
#[derive(Clone, Debug)]
pub struct Ensemble {
    /// Unique name.
    pub name: String,
    /// Indices of the member demons.
    pub members: Vec<usize>,
    /// How the members' action values become one action.
    pub rule: Box<dyn VotingRule>,
}

/// A policy that can be evaluated: a demon's greedy policy or an ensemble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyRef {
    /// The greedy policy of demon `i` (ties broken at random).
    Demon(usize),
    /// The vote of ensemble `i`.
    Ensemble(usize),
}

/// The demons of one run, their shared features, potentials and learner.
#[derive(Debug)]
pub struct Horde {
    features: Box<dyn FeatureMap>,
    learner: Box<dyn OffPolicyLearner>,
    potentials: Vec<Box<dyn Potential>>,
    demons: Vec<Demon>,
    ensembles: Vec<Ensemble>,
    terminal_potential: TerminalPotential,
    gamma: f64,
    num_actions: usize,
    // per-step scratch, allocated once
    x: Vec<usize>,
    x_next: Vec<usize>,
    phi: Vec<f64>,
    phi_next: Vec<f64>,
    rewards: Vec<f64>,
    x_eval: Vec<usize>,
    q_eval: Vec<f64>,
    prefs: Vec<f64>,
}

impl Horde {
    /// Assembles a Horde from *bound* parts (feature map and potentials
    /// already bound to the observation space) and initialises the learner.
    pub fn new(
        features: Box<dyn FeatureMap>,
        mut learner: Box<dyn OffPolicyLearner>,
        potentials: Vec<Box<dyn Potential>>,
        demons: Vec<Demon>,
        ensembles: Vec<Ensemble>,
        terminal_potential: TerminalPotential,
        num_actions: usize,
    ) -> Self {
        let shape = LearnerShape {
            num_features: features.num_features(),
            num_active: features.num_active(),
            num_actions,
            num_demons: demons.len(),
        };
        learner.init(shape);
        let gamma = learner.gamma();
        let na = shape.num_active;
        let max_members = ensembles
            .iter()
            .map(|e| e.members.len())
            .max()
            .unwrap_or(1)
            .max(1);
        Self {
            x: vec![0; na],
            x_next: vec![0; na],
            x_eval: vec![0; na],
            phi: vec![0.0; potentials.len()],
            phi_next: vec![0.0; potentials.len()],
            rewards: vec![0.0; demons.len()],
            q_eval: vec![0.0; max_members * num_actions],
            prefs: vec![0.0; num_actions],
            features,
            learner,
            potentials,
            demons,
            ensembles,
            terminal_potential,
            gamma,
            num_actions,
        }
    }

    /// The demons.
    pub fn demons(&self) -> &[Demon] {
        &self.demons
    }

    /// The ensembles.
    pub fn ensembles(&self) -> &[Ensemble] {
        &self.ensembles
    }

    /// The learner holding every demon's weights.
    pub fn learner(&self) -> &dyn OffPolicyLearner {
        self.learner.as_ref()
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Starts a learning episode at observation `obs` (clears traces).
    pub fn begin_episode(&mut self, obs: &[f64]) -> Result<(), FeatureError> {
        self.features.active(obs, &mut self.x)?;
        for (p, slot) in self.potentials.iter().zip(self.phi.iter_mut()) {
            *slot = p.value(obs);
        }
        self.learner.start_episode();
        Ok(())
    }

    /// Learns from the transition `(s, action, reward, s')`, where `s` is the
    /// observation of the previous call (or of `begin_episode`).
    /// `terminated` means `s'` is terminal; a time-out is not termination.
    pub fn learn(
        &mut self,
        action: usize,
        behaviour_prob: f64,
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
    ) -> Result<(), FeatureError> {
        self.features.active(next_obs, &mut self.x_next)?;
        for (p, slot) in self.potentials.iter().zip(self.phi_next.iter_mut()) {
            *slot = p.value(next_obs);
        }
        for (d, r) in self.demons.iter().zip(self.rewards.iter_mut()) {
            *r = match d.potential {
                None => reward,
                Some(i) => {
                    reward
                        + d.scale
                            * shaping(
                                self.gamma,
                                self.phi[i],
                                self.phi_next[i],
                                terminated,
                                self.terminal_potential,
                            )
                }
            };
        }
        self.learner.update(&Transition {
            active: &self.x,
            action,
            behaviour_prob,
            rewards: &self.rewards,
            next_active: &self.x_next,
            terminal: terminated,
        });
        std::mem::swap(&mut self.x, &mut self.x_next);
        std::mem::swap(&mut self.phi, &mut self.phi_next);
        Ok(())
    }

    /// The rewards every demon received on the last transition.
    pub fn last_rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Writes demon `demon`'s `Q(obs, ·)` into `out`.
    pub fn q_values(
        &mut self,
        demon: usize,
        obs: &[f64],
        out: &mut [f64],
    ) -> Result<(), FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        self.learner.q_values(demon, &self.x_eval, out);
        Ok(())
    }

    /// The action `policy` takes at `obs` (ties broken at random with `rng`).
    pub fn act(
        &mut self,
        policy: PolicyRef,
        obs: &[f64],
        rng: &mut dyn Rng,
    ) -> Result<usize, FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        let na = self.num_actions;
        match policy {
            PolicyRef::Demon(d) => {
                let q = &mut self.q_eval[..na];
                self.learner.q_values(d, &self.x_eval, q);
                Ok(argmax_random_ties(q, rng))
            }
            PolicyRef::Ensemble(e) => {
                let ens = &self.ensembles[e];
                let q = &mut self.q_eval[..ens.members.len() * na];
                for (row, &d) in q.chunks_exact_mut(na).zip(&ens.members) {
                    self.learner.q_values(d, &self.x_eval, row);
                }
                Ok(vote(ens.rule.as_ref(), q, na, &mut self.prefs, rng))
            }
        }
    }
}
