//! What decides each verdict: the claims' robustness to the tuned scales
//! and to the choices the paper leaves unstated.
//!
//! - **The picks.** The tuning sweep picks one scale per potential, but it
//!   cannot tell several scales apart from its pick ([`tuned_sets`]: Welch's
//!   two-sided test of their per-run means against the pick's gives
//!   p > [`ALPHA`], the test the claims use). The claims with tuned demons
//!   ([`TUNED_CLAIMS`]) are tested again for every combination of those
//!   scales ([`pick_sensitivity`]), on the scale-sensitivity folder
//!   (`experiments/paper/mountain_car_sensitivity.toml`), which holds every
//!   such demon and ensemble in one Horde per run. A claim is *robust to the
//!   picks* when every combination gives the verdict of the pick.
//! - **The choices.** An ablation folder (one changed setting of a paper
//!   experiment, at the experiment's own scale) has its claims tested on its
//!   own ([`ablation_verdicts`]); a claim whose verdict differs from the
//!   default's is *flipped* by that choice.

use crate::claims::{all_claims, Averages, Inputs, Verdict, ALPHA};
use crate::data::{PolicyRole, ResultSet, Series};
use crate::paper::{self, grid_name};
use crate::stats::{mean_sd, welch};
use std::collections::BTreeMap;

/// The claims that involve a tuned demon, each with the tuned potentials
/// (0 = position, 1 = height, 2 = speed) its verdict can depend on.
pub const TUNED_CLAIMS: [(&str, &[usize]); 10] = [
    ("MC-1a", &[0]),
    ("MC-1b", &[1]),
    ("MC-1c", &[2]),
    ("MC-2a", &[0, 1]),
    ("MC-2b", &[0, 1]),
    ("MC-3", &[0, 1, 2]),
    ("MC-5a", &[0, 1, 2]),
    ("MC-5b", &[0, 1, 2]),
    ("V-1", &[0, 1]),
    ("V-2", &[0, 1, 2]),
];

/// The scales of one potential that the tuning sweep cannot tell apart from
/// its pick.
#[derive(Clone, Debug, PartialEq)]
pub struct TunedSet {
    /// The potential (`position`, `height`, `speed`).
    pub potential: String,
    /// The picked scale (the best mean of the per-run means).
    pub pick: f64,
    /// Every scale with Welch p > [`ALPHA`] against the pick (the pick
    /// included, with p = 1), ascending, with its p-value.
    pub scales: Vec<(f64, f64)>,
}

/// For each of the paper's Mountain Car potentials that the sweep `tuning`
/// holds, its pick and the scales it cannot tell apart from the pick.
pub fn tuned_sets(tuning: &ResultSet) -> Vec<TunedSet> {
    let mut out = Vec::new();
    for (pot, _) in paper::MC_SHAPINGS {
        let mut members: Vec<(f64, Vec<f64>)> = tuning
            .series
            .iter()
            .filter_map(|(n, s)| {
                let (p, c) = n.split_once('@')?;
                let c = c.parse::<f64>().ok()?;
                (p == pot).then(|| (c, s.per_run_means()))
            })
            .collect();
        let key = |v: &[f64]| mean_sd(v).0;
        let Some(best) = members
            .iter()
            .max_by(|a, b| key(&a.1).total_cmp(&key(&b.1)))
            .cloned()
        else {
            continue;
        };
        members.sort_by(|a, b| a.0.total_cmp(&b.0));
        let scales = members
            .iter()
            .filter_map(|(c, v)| {
                let p = if *c == best.0 {
                    1.0
                } else {
                    welch(v, &best.1).p
                };
                (p > ALPHA).then_some((*c, p))
            })
            .collect();
        out.push(TunedSet {
            potential: pot.to_string(),
            pick: best.0,
            scales,
        });
    }
    out
}

/// The name, in the scale-sensitivity folder, of the demon shaped with
/// tuned potential `i` at `scale`: the suite's `d1`–`d3` at the pick,
/// `position@10` etc. otherwise.
pub fn tuned_demon(sets: &[TunedSet], i: usize, scale: f64) -> String {
    if scale == sets[i].pick {
        format!("d{}", i + 1)
    } else {
        grid_name(&sets[i].potential, scale)
    }
}

/// The name of ensemble `E1` (`scales` of length 2) or `E2` (length 3) of
/// the given scales with voting `rule`: the suite's `E1_rank` etc. at the
/// picks, `E1@10/3_rank`, `E2@10/3/30_majority` otherwise.
pub fn tuned_ensemble(sets: &[TunedSet], scales: &[f64], rule: &str) -> String {
    let at_pick = scales.iter().zip(sets).all(|(c, s)| *c == s.pick);
    let base = format!("E{}", scales.len() - 1);
    if at_pick {
        format!("{base}_{rule}")
    } else {
        let c: Vec<String> = scales.iter().map(|c| c.to_string()).collect();
        format!("{base}@{}_{rule}", c.join("/"))
    }
}

/// One claim's verdicts over the combinations of indistinguishable scales.
#[derive(Clone, Debug, PartialEq)]
pub struct PickRow {
    /// The claim (`MC-3`, …).
    pub id: String,
    /// Its verdict at the picked scales.
    pub at_pick: Verdict,
    /// Distinct combinations of the scales it depends on.
    pub combos: usize,
    /// Of those, how many reproduce it.
    pub reproduced: usize,
    /// Of those, how many could not be tested (a policy missing).
    pub not_run: usize,
    /// The combinations whose verdict differs from the pick's, as
    /// `position 10, height 3`.
    pub flips: Vec<String>,
    /// Of the tested combinations, how many have A significantly larger
    /// than B, and how many significantly smaller (Welch p < [`ALPHA`]; A
    /// and B as in the claim).
    pub a_larger: usize,
    /// See [`PickRow::a_larger`].
    pub a_smaller: usize,
}

impl PickRow {
    /// Every combination was tested and gives the pick's verdict.
    pub fn robust(&self) -> bool {
        self.not_run == 0 && self.flips.is_empty() && self.at_pick != Verdict::NotRun
    }

    /// The table cell: `robust (16 of 16 reproduce)`, `depends on the pick
    /// (5 of 16 reproduce)`.
    pub fn cell(&self) -> String {
        let of = format!("{} of {} reproduce", self.reproduced, self.combos);
        if self.at_pick == Verdict::NotRun {
            "not run".into()
        } else if self.not_run > 0 {
            format!("incomplete ({of}, {} not run)", self.not_run)
        } else if self.robust() {
            format!("robust ({of})")
        } else {
            format!("**depends on the pick** ({of})")
        }
    }
}

/// A tested combination: the bits of the scales the claim involves, its
/// verdict there, its label, and the sign of a significant difference A − B
/// (0 when not significant).
type Seen = (Vec<u64>, Verdict, String, i8);

/// The verdicts of [`TUNED_CLAIMS`] over every combination of the scales of
/// `sets`: the tuned demons and ensembles from `sens` (the scale-sensitivity
/// folder), the base learner from `sens` and E_C1, E_C2 from `main` (the
/// suite's folder; same seed, so the same behaviour streams). The first
/// combination evaluated is the picks'.
pub fn pick_sensitivity(main: &ResultSet, sens: &ResultSet, sets: &[TunedSet]) -> Vec<PickRow> {
    if sets.len() != 3 {
        return Vec::new();
    }
    let shell = ResultSet {
        dir: sens.dir.clone(),
        name: "mountain_car".into(),
        env_type: sens.env_type.clone(),
        seed: sens.seed,
        protocol: sens.protocol,
        measure: sens.measure.clone(),
        measure_source: sens.measure_source,
        policies: Vec::new(),
        roles: BTreeMap::new(),
        series: BTreeMap::new(),
        complete_runs: sens.complete_runs.clone(),
        meta: None,
        config_text: String::new(),
    };
    let mut combos: Vec<[f64; 3]> = vec![[sets[0].pick, sets[1].pick, sets[2].pick]];
    for &(a, _) in &sets[0].scales {
        for &(b, _) in &sets[1].scales {
            for &(c, _) in &sets[2].scales {
                if [a, b, c] != combos[0] {
                    combos.push([a, b, c]);
                }
            }
        }
    }
    // claim → (projection of the combination → verdict), in first-seen order
    let mut seen: Vec<(String, Vec<Seen>)> = TUNED_CLAIMS
        .iter()
        .map(|(id, _)| (id.to_string(), Vec::new()))
        .collect();
    for combo in &combos {
        let mut series: BTreeMap<String, Series> = BTreeMap::new();
        let mut take = |from: &ResultSet, name: &str, as_name: &str| {
            if let Some(s) = from.get(name) {
                let mut s = s.clone();
                s.name = as_name.to_string();
                series.insert(as_name.to_string(), s);
            }
        };
        take(sens, "base", "base");
        // found by what they are (potential and scale; voting and members),
        // not by name: a sweep may pick other scales than those the
        // folder's config names d1-d3
        let demons: Vec<Option<&str>> = combo
            .iter()
            .enumerate()
            .map(|(i, c)| demon_of(sens, &sets[i].potential, *c))
            .collect();
        for (i, d) in demons.iter().enumerate() {
            if let Some(d) = d {
                take(sens, d, &format!("d{}", i + 1));
            }
        }
        for rule in paper::RULES {
            for k in [2, 3] {
                let members: Option<Vec<&str>> = demons[..k].iter().copied().collect();
                if let Some(e) = members.and_then(|m| ensemble_of(sens, &m, rule)) {
                    take(sens, e, &format!("E{}_{rule}", k - 1));
                }
            }
        }
        for e in ["E_C1_rank", "E_C2_rank"] {
            take(main, e, e);
        }
        let mut view = shell.clone();
        view.series = series;
        let views = [view];
        let inputs = Inputs::new(&views);
        let claims = all_claims(&inputs, &Averages::default());
        for ((id, dims), (_, seen)) in TUNED_CLAIMS.iter().zip(seen.iter_mut()) {
            let Some(claim) = claims.iter().find(|c| c.id == *id) else {
                continue;
            };
            let key: Vec<u64> = dims.iter().map(|&d| combo[d].to_bits()).collect();
            if seen.iter().any(|x| x.0 == key) {
                continue;
            }
            let label: Vec<String> = dims
                .iter()
                .map(|&d| format!("{} {}", sets[d].potential, combo[d]))
                .collect();
            let sign = match claim.welch {
                Some(t) if t.p < ALPHA => t.t.signum() as i8,
                _ => 0,
            };
            seen.push((key, claim.verdict, label.join(", "), sign));
        }
    }
    seen.into_iter()
        .filter(|(_, v)| !v.is_empty())
        .map(|(id, v)| {
            let at_pick = v[0].1;
            PickRow {
                id,
                at_pick,
                combos: v.len(),
                reproduced: v.iter().filter(|x| x.1 == Verdict::Reproduced).count(),
                not_run: v.iter().filter(|x| x.1 == Verdict::NotRun).count(),
                flips: v
                    .iter()
                    .filter(|x| x.1 != at_pick && x.1 != Verdict::NotRun)
                    .map(|x| x.2.clone())
                    .collect(),
                a_larger: v.iter().filter(|x| x.3 > 0).count(),
                a_smaller: v.iter().filter(|x| x.3 < 0).count(),
            }
        })
        .collect()
}

/// Over every combination of the scales of `sets` for the potentials
/// `0..k` (`k` = 1 … 3), the policy with the lowest and the one with the
/// highest mean per-run value: potential `k − 1`'s demon alone when
/// `rule` is `None`, else the ensemble of the `k` demons with that voting.
/// Each as (mean, `position 10, height 3` label); `None` if a
/// combination's policy is missing.
pub fn spread(
    sens: &ResultSet,
    sets: &[TunedSet],
    k: usize,
    rule: Option<&str>,
) -> Option<((f64, String), (f64, String))> {
    let mut combos: Vec<Vec<f64>> = vec![Vec::new()];
    let dims: Vec<usize> = match rule {
        None => vec![k - 1],
        Some(_) => (0..k).collect(),
    };
    for &d in &dims {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                sets[d].scales.iter().map(move |&(x, _)| {
                    let mut c = c.clone();
                    c.push(x);
                    c
                })
            })
            .collect();
    }
    let mut found: Vec<(f64, String)> = Vec::new();
    for c in &combos {
        let demons: Option<Vec<&str>> = dims
            .iter()
            .zip(c)
            .map(|(&d, &x)| demon_of(sens, &sets[d].potential, x))
            .collect();
        let name = match rule {
            None => demons?.first().copied(),
            Some(r) => ensemble_of(sens, &demons?, r),
        }?;
        let mean = mean_sd(&sens.get(name)?.per_run_means()).0;
        let label: Vec<String> = dims
            .iter()
            .zip(c)
            .map(|(&d, x)| format!("{} {x}", sets[d].potential))
            .collect();
        found.push((mean, label.join(", ")));
    }
    let lo = found.iter().min_by(|a, b| a.0.total_cmp(&b.0))?.clone();
    let hi = found.iter().max_by(|a, b| a.0.total_cmp(&b.0))?.clone();
    Some((lo, hi))
}

/// The demon of `set` shaped with `potential` at `scale` (by its role).
fn demon_of<'s>(set: &'s ResultSet, potential: &str, scale: f64) -> Option<&'s str> {
    set.roles.iter().find_map(|(n, r)| match r {
        PolicyRole::Shaped {
            potential: p,
            scale: c,
        } if p == potential && *c == scale => Some(n.as_str()),
        _ => None,
    })
}

/// The ensemble of `set` with voting `rule` over exactly `members` (in
/// any order).
fn ensemble_of<'s>(set: &'s ResultSet, members: &[&str], rule: &str) -> Option<&'s str> {
    let mut want: Vec<&str> = members.to_vec();
    want.sort_unstable();
    set.roles.iter().find_map(|(n, r)| match r {
        PolicyRole::Ensemble { voting, members: m } if voting == rule => {
            let mut have: Vec<&str> = m.iter().map(String::as_str).collect();
            have.sort_unstable();
            (have == want).then_some(n.as_str())
        }
        _ => None,
    })
}

/// One ablation's claims, set beside the default's.
#[derive(Clone, Debug)]
pub struct AblationColumn {
    /// Short label: the config name without `ablation_`.
    pub label: String,
    /// The config's description.
    pub description: String,
    /// Whether its protocol (runs, episodes, evaluations) is that of the
    /// default it ablates; if not, its verdicts are not comparable (the
    /// tests' power differs) and it is left out of the flips.
    pub comparable: bool,
    /// The folder's own claims, by id.
    pub verdicts: BTreeMap<String, Verdict>,
    /// The folder (for its numbers).
    pub set: usize,
}

/// Each ablation of `inputs` with its own claims. `sets` is the slice
/// `inputs` was made from (an ablation is identified by its index).
pub fn ablation_verdicts(inputs: &Inputs<'_>, sets: &[ResultSet]) -> Vec<AblationColumn> {
    inputs
        .ablations
        .iter()
        .map(|a| {
            let own = Inputs::only(a);
            let avg = Averages::new(&own);
            let verdicts = all_claims(&own, &avg)
                .into_iter()
                .map(|c| (c.id, c.verdict))
                .collect();
            let primary = if a.env_type == "mountain_car" {
                inputs.mc.first()
            } else {
                inputs.cp.first()
            };
            let description = a
                .config_text
                .parse::<toml::Table>()
                .ok()
                .and_then(|t| t.get("description")?.as_str().map(str::to_string))
                .unwrap_or_default();
            AblationColumn {
                label: label_of(&a.name).to_string(),
                description,
                comparable: primary.is_some_and(|p| p.protocol == a.protocol),
                verdicts,
                set: sets
                    .iter()
                    .position(|s| std::ptr::eq(s, *a))
                    .unwrap_or(usize::MAX),
            }
        })
        .collect()
}

/// An ablation's short label: its config name without `ablation_` (and
/// without the `_quick` of a reduced config).
pub fn label_of(name: &str) -> &str {
    let name = name.strip_suffix("_quick").unwrap_or(name);
    name.strip_prefix("ablation_").unwrap_or(name)
}

/// The comparable ablations that flip claim `id` (its verdict there differs
/// from `default` and both were tested).
pub fn flipped_by<'a>(columns: &'a [AblationColumn], id: &str, default: Verdict) -> Vec<&'a str> {
    columns
        .iter()
        .filter(|c| c.comparable)
        .filter(|c| {
            c.verdicts.get(id).is_some_and(|v| {
                *v != Verdict::NotRun && default != Verdict::NotRun && *v != default
            })
        })
        .map(|c| c.label.as_str())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use horde::env::Measure;

    /// A folder of `env` whose policies have one evaluation per run: the
    /// values `mean + spread·z_r` over 200 runs, `z_r` a fixed zig-zag.
    fn folder(name: &str, env: &str, policies: &[(&str, f64)]) -> ResultSet {
        let runs = 200;
        let z = |r: usize| ((r * 7919) % 101) as f64 / 50.0 - 1.0;
        let series = policies
            .iter()
            .map(|(p, mean)| {
                let runs: BTreeMap<usize, Vec<f64>> =
                    (0..runs).map(|r| (r, vec![mean + 40.0 * z(r)])).collect();
                (
                    p.to_string(),
                    Series {
                        name: p.to_string(),
                        episodes: vec![5],
                        runs,
                        diverged_runs: 0,
                    },
                )
            })
            .collect();
        ResultSet {
            dir: name.into(),
            name: name.into(),
            env_type: env.into(),
            seed: Some(1),
            protocol: (100, 5, runs as i64),
            measure: Measure::RETURN,
            measure_source: crate::data::MeasureSource::Summary,
            policies: policies.iter().map(|p| p.0.to_string()).collect(),
            roles: policies
                .iter()
                .map(|(p, _)| (p.to_string(), role(p)))
                .collect(),
            series,
            complete_runs: (0..runs).collect(),
            meta: None,
            config_text: format!("name = \"{name}\"\ndescription = \"test {name}\"\n"),
        }
    }

    /// What the test folders' names mean: `base`, `d1`–`d3` (position 30,
    /// height 20, speed 50), `potential@scale`.
    fn role(name: &str) -> PolicyRole {
        let shaped = |p: &str, c: f64| PolicyRole::Shaped {
            potential: p.into(),
            scale: c,
        };
        match name {
            "base" => PolicyRole::Base,
            "d1" => shaped("position", 30.0),
            "d2" => shaped("height", 20.0),
            "d3" => shaped("speed", 50.0),
            _ => match name.split_once('@') {
                Some((p, c)) => shaped(p, c.parse().unwrap()),
                None => PolicyRole::Unknown,
            },
        }
    }

    fn tuning() -> ResultSet {
        folder(
            "mountain_car_tuning",
            "mountain_car",
            &[
                ("position@1", -300.0),
                ("position@10", -202.0),
                ("position@30", -200.0),
                ("height@20", -200.0),
                ("height@50", -260.0),
                ("speed@50", -150.0),
            ],
        )
    }

    #[test]
    fn the_sets_hold_the_pick_and_the_scales_the_sweep_cannot_tell_from_it() {
        let sets = tuned_sets(&tuning());
        assert_eq!(sets.len(), 3);
        assert_eq!(sets[0].potential, "position");
        assert_eq!(sets[0].pick, 30.0);
        let scales: Vec<f64> = sets[0].scales.iter().map(|s| s.0).collect();
        // a 2-step difference with sd ≈ 23 over 200 runs is no difference,
        // 100 steps is
        assert_eq!(scales, vec![10.0, 30.0]);
        assert!(sets[0].scales[0].1 > ALPHA && sets[0].scales[1].1 == 1.0);
        assert_eq!(
            sets[1].scales.iter().map(|s| s.0).collect::<Vec<_>>(),
            vec![20.0]
        );
        assert_eq!((sets[2].pick, sets[2].scales.len()), (50.0, 1));
    }

    #[test]
    fn names_follow_the_sensitivity_config() {
        let sets = tuned_sets(&tuning());
        assert_eq!(tuned_demon(&sets, 0, 30.0), "d1");
        assert_eq!(tuned_demon(&sets, 0, 10.0), "position@10");
        assert_eq!(tuned_ensemble(&sets, &[30.0, 20.0], "rank"), "E1_rank");
        assert_eq!(
            tuned_ensemble(&sets, &[10.0, 20.0, 50.0], "majority"),
            "E2@10/20/50_majority"
        );
    }

    #[test]
    fn a_claim_is_robust_only_if_every_combination_agrees() {
        let sets = tuned_sets(&tuning());
        // MC-1a holds at the pick (d1 beats the base) but not with
        // position@10, which is no better than the base here
        let sens = folder(
            "mountain_car_sensitivity",
            "mountain_car",
            &[
                ("base", -300.0),
                ("d1", -200.0),
                ("position@10", -301.0),
                ("d2", -200.0),
                ("d3", -150.0),
            ],
        );
        let main = folder("mountain_car", "mountain_car", &[("base", -300.0)]);
        let rows = pick_sensitivity(&main, &sens, &sets);
        let row = |id: &str| rows.iter().find(|r| r.id == id).unwrap();
        let a = row("MC-1a");
        assert_eq!(a.at_pick, Verdict::Reproduced);
        assert_eq!((a.combos, a.reproduced, a.not_run), (2, 1, 0));
        assert_eq!(a.flips, vec!["position 10".to_string()]);
        // d1 is significantly above the base, position@10 is not
        assert_eq!((a.a_larger, a.a_smaller), (1, 0));
        let ((lo, lo_at), (hi, hi_at)) = spread(&sens, &sets, 1, None).unwrap();
        assert_eq!(
            (lo_at.as_str(), hi_at.as_str()),
            ("position 10", "position 30")
        );
        assert!(
            (lo - -301.0).abs() < 1.0 && (hi - -200.0).abs() < 1.0,
            "{lo} {hi}"
        );
        // no ensembles in this folder
        assert!(spread(&sens, &sets, 3, Some("rank")).is_none());
        assert!(!a.robust());
        assert!(a.cell().contains("depends on the pick"));
        let b = row("MC-1b");
        assert!(b.robust(), "{b:?}");
        assert_eq!(b.cell(), "robust (1 of 1 reproduce)");
        // without ensembles the other claims cannot be tested
        assert_eq!(row("MC-3").at_pick, Verdict::NotRun);
        assert_eq!(row("MC-3").cell(), "not run");
    }

    #[test]
    fn an_ablation_flips_the_claims_whose_verdict_it_changes() {
        let main = folder(
            "mountain_car",
            "mountain_car",
            &[
                ("base", -300.0),
                ("d1", -200.0),
                ("d2", -200.0),
                ("d3", -150.0),
            ],
        );
        let abl = folder(
            "ablation_x",
            "mountain_car",
            &[
                ("base", -300.0),
                ("d1", -300.5),
                ("d2", -200.0),
                ("d3", -150.0),
            ],
        );
        let mut small = folder("ablation_small", "mountain_car", &[("base", -300.0)]);
        small.protocol.2 = 100;
        let sets = vec![main, abl, small];
        let inputs = Inputs::new(&sets);
        assert_eq!((inputs.mc.len(), inputs.ablations.len()), (1, 2));
        let cols = ablation_verdicts(&inputs, &sets);
        assert_eq!(cols[0].label, "x");
        assert_eq!(cols[0].description, "test ablation_x");
        assert!(cols[0].comparable && !cols[1].comparable);
        assert_eq!(cols[0].set, 1);
        assert_eq!(flipped_by(&cols, "MC-1a", Verdict::Reproduced), vec!["x"]);
        assert!(flipped_by(&cols, "MC-1b", Verdict::Reproduced).is_empty());
        // alone, an ablation is the experiment itself
        let alone = Inputs::new(&sets[1..2]);
        assert_eq!((alone.mc.len(), alone.ablations.len()), (1, 0));
    }
}
