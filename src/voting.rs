//! Voting rules: how an ensemble of demons picks one action.
//!
//! Each demon `d` casts a preference `v_d(s, a)` for every action; the
//! ensemble acts greedily on `P(s, a) = Σ_d v_d(s, a)`, ties broken at random
//! (Harutyunyan et al. 2015, §4.1, after Wiering & van Hasselt 2008).

use crate::error::Diagnostics;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// A rule turning the demons' action values into summed preferences.
///
/// # Contract
/// - `preferences` receives `q` as demons × actions (row-major, `q.len() =
///   demons * num_actions`) and **adds** each demon's votes into `prefs`
///   (length `num_actions`, zeroed by the caller);
/// - the result is invariant to the order of the demons (a permutation of the
///   rows of `q` changes nothing);
/// - it never panics on finite input.
#[typetag::serde(tag = "type")]
pub trait VotingRule: Send + Sync + Debug + dyn_clone::DynClone {
    /// Adds every demon's votes into `prefs`.
    fn preferences(&self, q: &[f64], num_actions: usize, prefs: &mut [f64]);

    /// Fewest demons the rule accepts (validated at load time).
    fn min_demons(&self) -> usize {
        1
    }

    /// Reports invalid parameters (fields relative to the rule's section).
    fn validate(&self, diag: &mut Diagnostics) {
        let _ = diag;
    }
}

dyn_clone::clone_trait_object!(VotingRule);

/// Index of a maximum of `values`, ties broken uniformly at random with `rng`.
/// Uses no random draw when the maximum is unique.
pub fn argmax_random_ties(values: &[f64], rng: &mut dyn Rng) -> usize {
    let mut best = f64::NEG_INFINITY;
    let mut first = 0;
    let mut k = 0usize;
    for (a, &v) in values.iter().enumerate() {
        if v > best {
            best = v;
            first = a;
            k = 1;
        } else if v == best {
            k += 1;
        }
    }
    if k <= 1 {
        return first;
    }
    let mut pick = rng.random_range(0..k);
    for (a, &v) in values.iter().enumerate() {
        if v == best {
            if pick == 0 {
                return a;
            }
            pick -= 1;
        }
    }
    first
}

/// The ensemble's action: greedy on the summed preferences of `rule`, ties
/// broken at random. `prefs` is scratch space of length `num_actions`.
pub fn vote(
    rule: &dyn VotingRule,
    q: &[f64],
    num_actions: usize,
    prefs: &mut [f64],
    rng: &mut dyn Rng,
) -> usize {
    prefs.iter_mut().for_each(|p| *p = 0.0);
    rule.preferences(q, num_actions, prefs);
    argmax_random_ties(prefs, rng)
}

/// Majority voting: each demon gives 1 to every action of maximal `Q`
/// (so a demon with tied maxima votes for all of them) and 0 to the others
/// (paper, Eq. 10).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Majority {}

#[typetag::serde(name = "majority")]
impl VotingRule for Majority {
    fn preferences(&self, q: &[f64], num_actions: usize, prefs: &mut [f64]) {
        for row in q.chunks_exact(num_actions) {
            let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for (p, &v) in prefs.iter_mut().zip(row) {
                if v == max {
                    *p += 1.0;
                }
            }
        }
    }
}

/// Rank voting: each demon ranks its actions by `Q`, from `n − 1` for the
/// most to `0` for the least preferred; `v(a) > v(a')` iff `Q(a) > Q(a')`
/// (paper, §4.1). Tied actions share a rank: an action's vote is the number
/// of actions with strictly smaller `Q`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rank {}

#[typetag::serde(name = "rank")]
impl VotingRule for Rank {
    fn preferences(&self, q: &[f64], num_actions: usize, prefs: &mut [f64]) {
        for row in q.chunks_exact(num_actions) {
            for (a, p) in prefs.iter_mut().enumerate() {
                let below = row.iter().filter(|&&v| v < row[a]).count();
                *p += below as f64;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{run_rng, Stream};

    fn prefs(rule: &dyn VotingRule, q: &[f64], n: usize) -> Vec<f64> {
        let mut p = vec![0.0; n];
        rule.preferences(q, n, &mut p);
        p
    }

    #[test]
    fn majority_counts_greedy_votes() {
        // three demons, three actions
        let q = [
            1.0, 5.0, 2.0, // votes action 1
            9.0, 0.0, 0.0, // votes action 0
            0.0, 3.0, 3.0, // tie: votes actions 1 and 2
        ];
        assert_eq!(prefs(&Majority {}, &q, 3), vec![1.0, 2.0, 1.0]);
        let mut rng = run_rng(1, 0, Stream::Evaluation);
        let mut scratch = [0.0; 3];
        assert_eq!(vote(&Majority {}, &q, 3, &mut scratch, &mut rng), 1);
    }

    #[test]
    fn rank_sums_ranks_with_shared_ties() {
        let q = [
            1.0, 5.0, 2.0, // ranks 0, 2, 1
            9.0, 0.0, 4.0, // ranks 2, 0, 1
            0.0, 3.0, 3.0, // ranks 0, 1, 1
        ];
        assert_eq!(prefs(&Rank {}, &q, 3), vec![2.0, 3.0, 3.0]);
        // Majority on the same table prefers action 1 alone; rank ties 1 and 2.
        assert_eq!(prefs(&Majority {}, &q, 3), vec![1.0, 2.0, 1.0]);
    }

    #[test]
    fn rank_and_majority_can_disagree() {
        // two demons love action 0; two others rank it last and action 1 second or first
        let q = [
            3.0, 2.0, 1.0, // 0 > 1 > 2
            3.0, 2.0, 1.0, // 0 > 1 > 2
            0.0, 1.0, 2.0, // 2 > 1 > 0
            0.0, 2.0, 1.0, // 1 > 2 > 0
        ];
        assert_eq!(prefs(&Majority {}, &q, 3), vec![2.0, 1.0, 1.0]);
        assert_eq!(prefs(&Rank {}, &q, 3), vec![4.0, 5.0, 3.0]);
        let mut rng = run_rng(2, 0, Stream::Evaluation);
        let mut scratch = [0.0; 3];
        assert_eq!(vote(&Majority {}, &q, 3, &mut scratch, &mut rng), 0);
        assert_eq!(vote(&Rank {}, &q, 3, &mut scratch, &mut rng), 1);
    }

    #[test]
    fn ties_are_broken_uniformly_at_random() {
        // all demons indifferent between actions 0 and 2
        let q = [1.0, 0.0, 1.0, 2.0, 1.0, 2.0];
        let mut rng = run_rng(5, 0, Stream::Evaluation);
        let mut scratch = [0.0; 3];
        let mut counts = [0usize; 3];
        let n = 20_000;
        for _ in 0..n {
            counts[vote(&Rank {}, &q, 3, &mut scratch, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        // Binomial(20000, 0.5): sd ≈ 71; 5 sd bound
        let dev = (counts[0] as f64 - n as f64 / 2.0).abs();
        assert!(dev < 355.0, "tie-breaking is biased: {counts:?}");
    }

    #[test]
    fn unique_maximum_uses_no_randomness() {
        let mut a = run_rng(5, 0, Stream::Evaluation);
        let b = a.clone();
        assert_eq!(argmax_random_ties(&[0.0, 2.0, 1.0], &mut a), 1);
        assert_eq!(a, b);
    }
}
