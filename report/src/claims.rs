//! The paper's claims, each tested on our results.
//!
//! A claim compares two policies (or averages of policies) by the per-run
//! mean of their evaluations (the paper's table statistic), or by the value
//! of one evaluation (first or last) where the paper speaks of the start or
//! the end of learning. Every comparison gives Welch's two-sided p-value
//! (the samples are treated as independent, as the paper's tables do) and,
//! for information, the paired p-value (all policies of one run learn from
//! the same behaviour stream, so runs pair up).

use crate::data::{ResultSet, Series};
use crate::paper::{self, grid_name};
use crate::stats::{mean_sd, paired, welch, TTest};
use serde::Serialize;

/// A policy (or an average of policies) and its name.
pub type Named<'a> = (&'a str, &'a Series);

/// Significance level of every claim.
pub const ALPHA: f64 = 0.05;

/// Whether a claim holds on our results.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Verdict {
    /// The claim holds.
    Reproduced,
    /// The claim does not hold.
    NotReproduced,
    /// The policies it needs are not in the results given.
    NotRun,
}

impl Verdict {
    /// The table cell.
    pub fn cell(self) -> &'static str {
        match self {
            Verdict::Reproduced => "**yes**",
            Verdict::NotReproduced => "**no**",
            Verdict::NotRun => "not run",
        }
    }
}

/// What a comparison expects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Expect {
    /// `a` is better than `b` (larger), p < 0.05.
    Better,
    /// No significant difference, p > 0.05.
    Same,
}

/// Which statistic of each run is compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Stat {
    /// The mean of the run's evaluations.
    RunMean,
    /// The run's first evaluation.
    First,
    /// The run's last evaluation.
    Last,
}

impl Stat {
    fn values(self, s: &Series) -> Vec<f64> {
        match self {
            Stat::RunMean => s.per_run_means(),
            Stat::First => s.at(0),
            Stat::Last => s.at(s.episodes.len().saturating_sub(1)),
        }
    }

    fn paired_values(self, a: &Series, b: &Series) -> (Vec<f64>, Vec<f64>) {
        let runs = a.common_runs(b);
        let pick = |s: &Series| -> Vec<f64> {
            runs.iter()
                .map(|r| {
                    let v = &s.runs[r];
                    match self {
                        Stat::RunMean => v.iter().sum::<f64>() / v.len().max(1) as f64,
                        Stat::First => v[0],
                        Stat::Last => v[v.len() - 1],
                    }
                })
                .collect()
        };
        (pick(a), pick(b))
    }

    fn describe(self) -> &'static str {
        match self {
            Stat::RunMean => "per-run mean",
            Stat::First => "first evaluation",
            Stat::Last => "last evaluation",
        }
    }
}

/// One claim of the paper, tested.
#[derive(Clone, Debug, Serialize)]
pub struct Claim {
    /// Short id (`MC-1`, …).
    pub id: String,
    /// The paper's statement (paraphrased closely, with its section).
    pub statement: String,
    /// Our numbers.
    pub ours: String,
    /// The test made.
    pub test: String,
    /// Welch's two-sided p-value.
    pub p: Option<f64>,
    /// Welch's t, df.
    pub welch: Option<TTest>,
    /// The paired test, for information.
    pub paired: Option<TTest>,
    /// The verdict.
    pub verdict: Verdict,
}

/// Formats a number for a table: one decimal.
pub fn fmt1(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else {
        format!("{x:.1}")
    }
}

/// Formats a p-value.
pub fn fmt_p(p: f64) -> String {
    if p.is_nan() {
        "–".into()
    } else if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// `mean ± sd` of values.
pub fn pm(values: &[f64]) -> String {
    let (m, s) = mean_sd(values);
    format!("{} ± {}", fmt1(m), fmt1(s))
}

/// Compares `a` with `b` on `stat`.
pub fn compare(
    id: &str,
    statement: &str,
    a: Option<(&str, &Series)>,
    b: Option<(&str, &Series)>,
    stat: Stat,
    expect: Expect,
) -> Claim {
    let test = match expect {
        Expect::Better => format!("{} of A > B, Welch p < {ALPHA}", stat.describe()),
        Expect::Same => format!("{}: Welch p > {ALPHA}", stat.describe()),
    };
    let (Some((an, a)), Some((bn, b))) = (a, b) else {
        return Claim {
            id: id.into(),
            statement: statement.into(),
            ours: "the policies are not in the results given".into(),
            test,
            p: None,
            welch: None,
            paired: None,
            verdict: Verdict::NotRun,
        };
    };
    let (va, vb) = (stat.values(a), stat.values(b));
    let w = welch(&va, &vb);
    let (pa, pb) = stat.paired_values(a, b);
    let pr = paired(&pa, &pb);
    let (ma, _) = mean_sd(&va);
    let (mb, _) = mean_sd(&vb);
    let verdict = if w.p.is_nan() {
        Verdict::NotRun
    } else {
        match expect {
            Expect::Better if ma > mb && w.p < ALPHA => Verdict::Reproduced,
            Expect::Same if w.p > ALPHA => Verdict::Reproduced,
            _ => Verdict::NotReproduced,
        }
    };
    let mut ours = format!(
        "A = {an}: {} vs B = {bn}: {} (n = {}, {})",
        pm(&va),
        pm(&vb),
        va.len(),
        vb.len()
    );
    if expect == Expect::Same && w.p < ALPHA {
        ours.push_str(if ma > mb {
            "; A significantly better"
        } else {
            "; A significantly worse"
        });
    }
    Claim {
        id: id.into(),
        statement: statement.into(),
        ours,
        test,
        p: Some(w.p),
        welch: Some(w),
        paired: Some(pr),
        verdict,
    }
}

/// The result folders given to the report, by role.
#[derive(Debug)]
pub struct Inputs<'a> {
    /// Mountain Car experiments (not sweeps).
    pub mc: Vec<&'a ResultSet>,
    /// Cart-Pole experiments.
    pub cp: Vec<&'a ResultSet>,
    /// Tuning sweeps.
    pub tuning: Vec<&'a ResultSet>,
    /// The scale-sensitivity folder ([`paper::SENSITIVITY`]), when a main
    /// Mountain Car folder is given too (alone, it is a Mountain Car
    /// experiment like any other).
    pub sensitivity: Vec<&'a ResultSet>,
    /// Ablations ([`paper::is_ablation`]) given together with a main folder
    /// of their environment: their claims are tested on their own and set
    /// beside the main folder's (alone, an ablation is the experiment).
    pub ablations: Vec<&'a ResultSet>,
    /// Anything else.
    pub other: Vec<&'a ResultSet>,
}

impl<'a> Inputs<'a> {
    /// Sorts `sets` by role.
    pub fn new(sets: &'a [ResultSet]) -> Self {
        let mut me = Inputs {
            mc: vec![],
            cp: vec![],
            tuning: vec![],
            sensitivity: vec![],
            ablations: vec![],
            other: vec![],
        };
        // (`horde reproduce --quick` names its reduced configs `NAME_quick`)
        let is_sensitivity =
            |s: &ResultSet| s.name.strip_suffix("_quick").unwrap_or(&s.name) == paper::SENSITIVITY;
        let secondary = |s: &ResultSet| is_sensitivity(s) || paper::is_ablation(&s.name);
        let has_primary = |env: &str| {
            sets.iter()
                .any(|s| s.env_type == env && !s.is_tuning() && !secondary(s))
        };
        for s in sets {
            if s.is_tuning() {
                me.tuning.push(s);
            } else if secondary(s) && has_primary(&s.env_type) {
                if is_sensitivity(s) {
                    me.sensitivity.push(s);
                } else {
                    me.ablations.push(s);
                }
            } else if s.env_type == "mountain_car" {
                me.mc.push(s);
            } else if s.env_type == "cart_pole" {
                me.cp.push(s);
            } else {
                me.other.push(s);
            }
        }
        me
    }

    /// The inputs of one folder alone (an ablation's own claims).
    pub fn only(set: &'a ResultSet) -> Self {
        let mut me = Inputs::new(std::slice::from_ref(set));
        // a sensitivity folder alone is a Mountain Car experiment already
        me.sensitivity.clear();
        me
    }

    fn find(sets: &[&'a ResultSet], names: &[String]) -> Option<(&'a str, &'a Series)> {
        for n in names {
            for s in sets {
                if let Some((k, v)) = s.series.get_key_value(n.as_str()) {
                    return Some((k.as_str(), v));
                }
            }
        }
        None
    }

    /// A Mountain Car policy by any of `names`.
    pub fn mc(&self, names: &[&str]) -> Option<(&'a str, &'a Series)> {
        Self::find(
            &self.mc,
            &names.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    }

    /// A Mountain Car ensemble `base` with voting `rule`.
    pub fn mc_ens(&self, base: &str, rule: &str) -> Option<(&'a str, &'a Series)> {
        Self::find(&self.mc, &paper::ensemble_names(base, rule, &[base]))
    }

    /// A Cart-Pole policy by any of `names`.
    pub fn cp(&self, names: &[&str]) -> Option<(&'a str, &'a Series)> {
        Self::find(
            &self.cp,
            &names.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    }

    /// A Cart-Pole ensemble (`E1_C`, `E2_C`, `E_C`) with voting `rule`; with
    /// rank, the names of `experiments/cartpole.toml` (`E1`, `E2`, `E`) too.
    pub fn cp_ens(&self, base: &str, rule: &str) -> Option<(&'a str, &'a Series)> {
        let alias = match base {
            "E1_C" => "E1",
            "E2_C" => "E2",
            _ => "E",
        };
        Self::find(&self.cp, &paper::ensemble_names(base, rule, &[base, alias]))
    }

    /// The demons of `potential` over `scales` in `sets` (all must exist).
    pub fn grid(
        sets: &[&'a ResultSet],
        potential: &str,
        scales: &[f64],
    ) -> Option<Vec<(&'a str, &'a Series)>> {
        scales
            .iter()
            .map(|&c| Self::find(sets, &[grid_name(potential, c)]))
            .collect()
    }
}

/// The per-shaping averages the claims and figures use, computed once.
#[derive(Debug, Default)]
pub struct Averages {
    /// Mountain Car: (potential, range index 0 = C₁, 1 = C₂) → average.
    pub mc: Vec<((String, usize), Series)>,
    /// Cart-Pole: potential → average over C.
    pub cp: Vec<(String, Series)>,
}

impl Averages {
    /// Computes every average whose demons are all present.
    pub fn new(inputs: &Inputs<'_>) -> Self {
        let mut me = Averages::default();
        for (pot, _) in paper::MC_SHAPINGS {
            for (j, range) in [paper::C1, paper::C2].iter().enumerate() {
                if let Some(members) = Inputs::grid(&inputs.mc, pot, range) {
                    let refs: Vec<&Series> = members.iter().map(|m| m.1).collect();
                    let name = format!("mean {pot}@C{}", j + 1);
                    if let Some(avg) = Series::average(&name, &refs) {
                        me.mc.push(((pot.to_string(), j), avg));
                    }
                }
            }
        }
        for (pot, _) in paper::CP_SHAPINGS {
            if let Some(members) = Inputs::grid(&inputs.cp, pot, &paper::C2) {
                let refs: Vec<&Series> = members.iter().map(|m| m.1).collect();
                if let Some(avg) = Series::average(&format!("mean {pot}@C"), &refs) {
                    me.cp.push((pot.to_string(), avg));
                }
            }
        }
        me
    }

    /// The Mountain Car average of `potential` over range `j`.
    pub fn mc(&self, potential: &str, j: usize) -> Option<(&str, &Series)> {
        self.mc
            .iter()
            .find(|((p, r), _)| p == potential && *r == j)
            .map(|(_, s)| (s.name.as_str(), s))
    }

    /// The Cart-Pole average of `potential`.
    pub fn cp(&self, potential: &str) -> Option<(&str, &Series)> {
        self.cp
            .iter()
            .find(|(p, _)| p == potential)
            .map(|(_, s)| (s.name.as_str(), s))
    }
}

/// Best and worst (by mean of the per-run means) of a list of series.
pub fn best_worst<'a>(members: &[(&'a str, &'a Series)]) -> Option<(Named<'a>, Named<'a>)> {
    let key = |s: &Series| mean_sd(&s.per_run_means()).0;
    let best = members
        .iter()
        .copied()
        .max_by(|a, b| key(a.1).total_cmp(&key(b.1)))?;
    let worst = members
        .iter()
        .copied()
        .min_by(|a, b| key(a.1).total_cmp(&key(b.1)))?;
    Some((best, worst))
}

/// Every claim of the paper, tested on `inputs`.
pub fn all_claims(inputs: &Inputs<'_>, avg: &Averages) -> Vec<Claim> {
    let mut out = Vec::new();
    let base = inputs.mc(&["base"]);
    let d = |i: usize| inputs.mc(&[&format!("d{i}")]);
    let shapings = ["position (d1)", "height (d2)", "speed (d3)"];
    for (i, what) in shapings.iter().enumerate() {
        out.push(compare(
            &format!("MC-1{}", (b'a' + i as u8) as char),
            &format!(
                "Mountain Car (§5.1.1): \"the individual shapings alone aid the learning significantly\" (latent setting): {what} beats the base learner"
            ),
            d(i + 1),
            base,
            Stat::RunMean,
            Expect::Better,
        ));
    }
    let e1 = inputs.mc_ens("E1", "rank");
    let e2 = inputs.mc_ens("E2", "rank");
    for (k, i) in [1usize, 2].iter().enumerate() {
        out.push(compare(
            &format!("MC-2{}", (b'a' + k as u8) as char),
            &format!("Mountain Car (§5.1.1): E₁ = ⟨d₁, d₂⟩ outperforms both its components: E₁ beats d{i}"),
            e1,
            d(*i),
            Stat::RunMean,
            Expect::Better,
        ));
    }
    out.push(compare(
        "MC-3",
        "Mountain Car (§5.1.1): E₂ = ⟨d₁, d₂, d₃⟩ matches the best component d₃ (p > 0.05)",
        e2,
        d(3),
        Stat::RunMean,
        Expect::Same,
    ));
    let heights = Inputs::grid(&inputs.mc, "height", &paper::C1);
    let (hb, hw) = match heights.as_deref().and_then(best_worst) {
        Some((b, w)) => (Some(b), Some(w)),
        None => (None, None),
    };
    out.push(compare(
        "MC-4",
        "Mountain Car (§5.1.2, Fig. scale effect): \"even small differences in scale have dramatic effect\": the best Φ₂ scale of C₁ beats the worst",
        hb,
        hw,
        Stat::RunMean,
        Expect::Better,
    ));
    for (k, r) in ["E_C1", "E_C2"].iter().enumerate() {
        out.push(compare(
            &format!("MC-5{}", (b'a' + k as u8) as char),
            &format!(
                "Mountain Car (§5.1.2): {} (all three shapings on C{}, 16 demons with the base) is statistically the same as the tuned E₂ (p > 0.05)",
                r,
                k + 1
            ),
            inputs.mc_ens(r, "rank"),
            e2,
            Stat::RunMean,
            Expect::Same,
        ));
    }
    let cbase = inputs.cp(&["base"]);
    let ens = [
        ("E1_C", "E¹_C (angle)"),
        ("E2_C", "E²_C (angular speed)"),
        ("E_C", "E_C (both)"),
    ];
    for (k, (e, what)) in ens.iter().enumerate() {
        out.push(compare(
            &format!("CP-1{}", (b'a' + k as u8) as char),
            &format!("Cart-Pole (§5.2.1): all ensembles improve over the base learner: {what}"),
            inputs.cp_ens(e, "rank"),
            cbase,
            Stat::RunMean,
            Expect::Better,
        ));
    }
    for (k, (pot, what)) in paper::CP_SHAPINGS.iter().enumerate() {
        out.push(compare(
            &format!("CP-2{}", (b'a' + k as u8) as char),
            &format!("Cart-Pole (§5.2.1): the ensemble averages improve over the base learner: the mean of the {what} demons across C"),
            avg.cp(pot),
            cbase,
            Stat::RunMean,
            Expect::Better,
        ));
    }
    out.push(compare(
        "CP-3",
        "Cart-Pole (§5.2.1): E²_C matches the average of its components (they perform similarly)",
        inputs.cp_ens("E2_C", "rank"),
        avg.cp("angular_speed"),
        Stat::RunMean,
        Expect::Same,
    ));
    out.push(compare(
        "CP-4",
        "Cart-Pole (§5.2.1): E¹_C does much better than the average of its components",
        inputs.cp_ens("E1_C", "rank"),
        avg.cp("angle"),
        Stat::RunMean,
        Expect::Better,
    ));
    for (k, e) in ["E1_C", "E2_C"].iter().enumerate() {
        out.push(compare(
            &format!("CP-5{}", (b'a' + k as u8) as char),
            &format!(
                "Cart-Pole (§5.2.1): E_C starts out better than both E¹_C and E²_C: E_C beats {} at the first evaluation",
                if k == 0 { "E¹_C" } else { "E²_C" }
            ),
            inputs.cp_ens("E_C", "rank"),
            inputs.cp_ens(e, "rank"),
            Stat::First,
            Expect::Better,
        ));
    }
    out.push(compare(
        "CP-6",
        "Cart-Pole (§5.2.1): the final performance of E_C matches that of E¹_C",
        inputs.cp_ens("E_C", "rank"),
        inputs.cp_ens("E1_C", "rank"),
        Stat::Last,
        Expect::Same,
    ));
    out.push(compare(
        "CP-7",
        "Cart-Pole (§5.2.1): at the end E_C significantly improves over the average across the scale range (of the angle shaping)",
        inputs.cp_ens("E_C", "rank"),
        avg.cp("angle"),
        Stat::Last,
        Expect::Better,
    ));
    let mut k = 0;
    for e in ["E1", "E2", "E_C1", "E_C2"] {
        let (r, m) = (inputs.mc_ens(e, "rank"), inputs.mc_ens(e, "majority"));
        out.push(compare(
            &format!("V-{}", {
                k += 1;
                k
            }),
            &format!("§5: rank and majority voting do not differ significantly (p > 0.05): Mountain Car {e}"),
            r,
            m,
            Stat::RunMean,
            Expect::Same,
        ));
    }
    for e in ["E1_C", "E2_C", "E_C"] {
        let (r, m) = (inputs.cp_ens(e, "rank"), inputs.cp_ens(e, "majority"));
        // without a majority variant there is nothing to compare
        let r = if m.is_some() { r } else { None };
        out.push(compare(
            &format!("V-{}", {
                k += 1;
                k
            }),
            &format!("§5: rank and majority voting do not differ significantly (p > 0.05): Cart-Pole {e}"),
            r,
            m,
            Stat::RunMean,
            Expect::Same,
        ));
    }
    out
}
