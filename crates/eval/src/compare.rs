//! The study set against the paper, computed rather than typed: rank agreement of the 8 setups
//! per (target, size), Wilson intervals for pooled success rates, and the paper's claims checked
//! one by one against thresholds written here, each verdict with the numbers behind it.
//!
//! Sizes are matched by rank: a study's smallest, middle and largest dataset size stand for the
//! paper's 500K, 2M and 8M (the CPU preset keeps the paper's 1 : 4 : 16 ratio).
//! This module owns the statistics and the claims; the report module lays them out.

/// Ranks 1..n with ties given the mean of the ranks they span (the "fractional" ranking that
/// Spearman's ρ with ties needs).
pub fn average_ranks(xs: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..xs.len()).collect();
    idx.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut ranks = vec![0.0; xs.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && xs[idx[j + 1]] == xs[idx[i]] {
            j += 1;
        }
        // Positions i..=j (0-based) share the mean of ranks i+1..=j+1.
        let r = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            ranks[k] = r;
        }
        i = j + 1;
    }
    ranks
}

fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return None;
    }
    Some(sab / (saa * sbb).sqrt())
}

/// Spearman's rank correlation with ties (Pearson's r of the average ranks). `None` when the
/// lists differ in length, have fewer than 2 entries, or either is constant (every setup
/// tied: the ranking says nothing).
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    pearson(&average_ranks(a), &average_ranks(b))
}

/// z of a two-sided 95 % normal interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for `successes` out of `n` trials (95 % with `Z95`). Unlike the
/// normal approximation it stays inside [0, 1] and is not empty at 0 or n successes.
pub fn wilson(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// One DP cell as the claims read it: success rate and tracking (means over seeds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub success: f64,
    pub tracking: f64,
}

/// What the claims look up: a DP cell by (target, setup, size rank 0/1/2) and the expert's
/// tracking per target. Implemented by the study's results (ours) and by the paper's tables.
pub trait Lookup {
    fn cell(&self, target: &str, setup: &str, size_rank: usize) -> Option<Cell>;
    fn expert_tracking(&self, target: &str) -> Option<f64>;
    /// The setups present, in table order.
    fn setups(&self) -> Vec<String>;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Reproduced,
    Partly,
    Not,
    /// A cell the claim needs is missing (the study is unfinished or smaller).
    Untested,
}

impl Verdict {
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Partly => "partly",
            Verdict::Not => "not",
            Verdict::Untested => "untested",
        }
    }
}

/// One measured condition of a claim: what was checked, our value, the paper's, and whether
/// ours meets the condition (`None`: the cell is missing).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Check {
    pub what: String,
    pub ours: Option<f64>,
    pub paper: Option<f64>,
    pub pass: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Finding {
    pub claim: &'static str,
    /// The condition each check applies, in words.
    pub rule: &'static str,
    pub verdict: Verdict,
    pub checks: Vec<Check>,
}

/// Success at or below this counts as failing (the paper's failing cells are ≤ 0.16).
pub const FAILS_AT_MOST: f64 = 0.2;
/// The paper's "≥ 0.94 at 2M" claim.
pub const WALKS_AT_LEAST: f64 = 0.94;
/// "Needs 8M": below this at the middle size …
pub const MID_BELOW: f64 = 0.5;
/// … and at least this at the largest (the paper's randomized-target values are 0.79–0.82).
pub const LARGE_AT_LEAST: f64 = 0.75;
/// "Partial": strictly between failing and walking (the paper: 0.43–0.49).
pub const PARTIAL: (f64, f64) = (0.2, 0.9);
/// "Tracks like the expert": within this many m/s of the expert (the paper: +0.01).
pub const TRACKS_WITHIN_MPS: f64 = 0.05;
/// The "best DP" is the best-tracking cell among those with at least this success.
pub const BEST_MIN_SUCCESS: f64 = 0.9;

/// The targets' names as the result rows spell them.
const TARGETS: [&str; 2] = [
    crate::target::Target::ALL[0].name(),
    crate::target::Target::ALL[1].name(),
];
pub const PAPER_SIZES: [&str; 3] = ["500K", "2M", "8M"];

fn verdict(checks: &[Check]) -> Verdict {
    if checks.is_empty() || checks.iter().any(|c| c.pass.is_none()) {
        return Verdict::Untested;
    }
    let passed = checks.iter().filter(|c| c.pass == Some(true)).count();
    if passed == checks.len() {
        Verdict::Reproduced
    } else if passed > 0 {
        Verdict::Partly
    } else {
        Verdict::Not
    }
}

fn success_check(
    ours: &dyn Lookup,
    paper: &dyn Lookup,
    target: &str,
    setup: &str,
    rank: usize,
    what: String,
    ok: impl Fn(f64) -> bool,
) -> Check {
    let o = ours.cell(target, setup, rank).map(|c| c.success);
    Check {
        what,
        ours: o,
        paper: paper.cell(target, setup, rank).map(|c| c.success),
        pass: o.map(ok),
    }
}

fn label(target: &str, setup: &str, rank: usize) -> String {
    format!("{target}, {setup}, {}", PAPER_SIZES[rank])
}

/// Whether `l` has every setup at all three sizes on `target`.
fn complete(l: &dyn Lookup, target: &str) -> bool {
    l.setups()
        .iter()
        .all(|s| (0..3).all(|r| l.cell(target, s, r).is_some()))
}

/// On target `t`: the best-tracking DP cell with success ≥ BEST_MIN_SUCCESS, its tracking
/// minus the expert's.
fn best_dp_check(ours: &dyn Lookup, paper: &dyn Lookup, t: &str) -> Check {
    let best = |l: &dyn Lookup| -> Option<(f64, String)> {
        let mut b: Option<(f64, String)> = None;
        for s in l.setups() {
            for (r, size) in PAPER_SIZES.iter().enumerate() {
                if let Some(c) = l.cell(t, &s, r) {
                    if c.success >= BEST_MIN_SUCCESS
                        && b.as_ref().is_none_or(|(x, _)| c.tracking < *x)
                    {
                        b = Some((c.tracking, format!("{s}, {size}")));
                    }
                }
            }
        }
        b
    };
    let gap = |l: &dyn Lookup| -> Option<(f64, String)> {
        let (tr, at) = best(l)?;
        Some((tr - l.expert_tracking(t)?, at))
    };
    let o = gap(ours);
    Check {
        what: format!(
            "{t}: best DP ({}) tracking − expert's, m/s",
            o.as_ref().map_or("none walks", |(_, at)| at.as_str())
        ),
        ours: o.as_ref().map(|(g, _)| *g),
        paper: gap(paper).map(|(g, _)| g),
        pass: match (&o, ours.expert_tracking(t)) {
            (Some((g, _)), _) => Some(*g <= TRACKS_WITHIN_MPS),
            // No DP walks: the claim fails, once every cell is in (a study still running
            // may walk at a size it has not reached).
            (None, Some(_)) if complete(ours, t) => Some(false),
            _ => None,
        },
    }
}

/// A finding with its verdict from its checks.
fn finding(claim: &'static str, rule: &'static str, checks: Vec<Check>) -> Finding {
    Finding {
        claim,
        rule,
        verdict: verdict(&checks),
        checks,
    }
}

/// The paper's six claims (paper §5; the list), each checked on `ours` with the
/// paper's value beside every number.
pub fn findings(ours: &dyn Lookup, paper: &dyn Lookup) -> Vec<Finding> {
    let mut out = Vec::new();
    let fails = |s: f64| s <= FAILS_AT_MOST;

    let mut checks = Vec::new();
    for t in TARGETS {
        for r in 0..3 {
            checks.push(success_check(
                ours,
                paper,
                t,
                "none",
                r,
                label(t, "none", r),
                fails,
            ));
        }
    }
    out.push(finding(
        "No randomization fails at every size",
        "success ≤ 0.2 for `none` at every size, on both targets",
        checks,
    ));

    let mut checks = Vec::new();
    for t in TARGETS {
        for s in ours.setups() {
            checks.push(success_check(ours, paper, t, &s, 0, label(t, &s, 0), fails));
        }
    }
    out.push(finding(
        "500K fails for every setup",
        "success ≤ 0.2 for every setup at the smallest size, on both targets",
        checks,
    ));

    let mut checks = Vec::new();
    for t in TARGETS {
        for s in ["perturbations", "terrain+perturbations", "all"] {
            checks.push(success_check(ours, paper, t, s, 1, label(t, s, 1), |x| {
                x >= WALKS_AT_LEAST
            }));
        }
    }
    out.push(finding(
        "Perturbations, terrain+perturbations and all reach ≥ 0.94 at 2M on both targets",
        "success ≥ 0.94 at the middle size",
        checks,
    ));

    let mut checks = Vec::new();
    for t in TARGETS {
        for s in ["scales", "init-state"] {
            checks.push(success_check(ours, paper, t, s, 1, label(t, s, 1), |x| {
                x < MID_BELOW
            }));
            checks.push(success_check(ours, paper, t, s, 2, label(t, s, 2), |x| {
                x >= LARGE_AT_LEAST
            }));
        }
    }
    out.push(finding(
        "Scales and init-state need 8M",
        "success < 0.5 at the middle size and ≥ 0.75 at the largest",
        checks,
    ));

    let mut checks = Vec::new();
    for r in [1, 2] {
        checks.push(success_check(
            ours,
            paper,
            "randomized",
            "dynamics",
            r,
            label("randomized", "dynamics", r),
            |x| x > PARTIAL.0 && x < PARTIAL.1,
        ));
    }
    out.push(finding(
        "Dynamics alone stays partial on the randomized target",
        "0.2 < success < 0.9 for `dynamics` at the middle and largest sizes (randomized target)",
        checks,
    ));

    let mut checks = Vec::new();
    for t in TARGETS {
        checks.push(best_dp_check(ours, paper, t));
    }
    out.push(finding(
        "The best DP tracks like the expert",
        "the best-tracking DP cell with success ≥ 0.9 tracks within 0.05 m/s of the expert",
        checks,
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn average_ranks_share_tied_positions() {
        assert_eq!(average_ranks(&[10.0, 20.0, 30.0]), vec![1.0, 2.0, 3.0]);
        // 0, 0, 0 share ranks 1–3 → 2; 0.5 is 4th; 1, 1 share 5–6 → 5.5.
        assert_eq!(
            average_ranks(&[1.0, 0.0, 0.5, 0.0, 1.0, 0.0]),
            vec![5.5, 2.0, 4.0, 2.0, 5.5, 2.0]
        );
    }

    #[test]
    fn spearman_against_hand_computed_values() {
        // No ties: d = (0, 0, 1, −1) … ρ = 1 − 6Σd²/(n(n²−1)) = 1 − 12/60 = 0.8.
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 2.0, 4.0, 3.0]).unwrap();
        assert!((r - 0.8).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Ties, by hand: a = (0, 0, 1, 1) → ranks (1.5, 1.5, 3.5, 3.5);
        // b = (0.1, 0.3, 0.2, 0.9) → ranks (1, 3, 2, 4). Centred: a (−1, −1, 1, 1),
        // b (−1.5, 0.5, −0.5, 1.5); Σab = 1.5 − 0.5 − 0.5 + 1.5 = 2; Σa² = 4; Σb² = 5;
        // ρ = 2 / √20 = 0.4472…
        let r = spearman(&[0.0, 0.0, 1.0, 1.0], &[0.1, 0.3, 0.2, 0.9]).unwrap();
        assert!((r - 2.0 / 20f64.sqrt()).abs() < 1e-12, "{r}");
        // A constant list carries no ranking.
        assert_eq!(spearman(&[0.0, 0.0, 0.0], &[0.1, 0.2, 0.3]), None);
        assert_eq!(spearman(&[1.0], &[1.0]), None);
        assert_eq!(spearman(&[1.0, 2.0], &[1.0]), None);
    }

    #[test]
    fn wilson_against_hand_computed_values() {
        // 8 of 10, z = 1.96: centre (0.8 + 0.19208)/1.38416 = 0.71674; half-width
        // 1.96/1.38416 · √(0.016 + 0.009604) = 0.22664 → [0.4902, 0.9433].
        let (lo, hi) = wilson(8, 10, 1.96);
        assert!(
            (lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4,
            "{lo} {hi}"
        );
        // 0 of 300 (3 seeds × 100 episodes): [0, z²/(n + z²)] = [0, 0.01264].
        let (lo, hi) = wilson(0, 300, Z95);
        assert!(lo.abs() < 1e-15, "{lo}");
        assert!((hi - Z95 * Z95 / (300.0 + Z95 * Z95)).abs() < 1e-12, "{hi}");
        let (lo, hi) = wilson(300, 300, Z95);
        assert!((lo - 300.0 / (300.0 + Z95 * Z95)).abs() < 1e-12 && (hi - 1.0).abs() < 1e-15);
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }

    struct Table {
        cells: HashMap<(String, String, usize), Cell>,
        expert: f64,
    }

    impl Lookup for Table {
        fn cell(&self, t: &str, s: &str, r: usize) -> Option<Cell> {
            self.cells.get(&(t.into(), s.into(), r)).copied()
        }
        fn expert_tracking(&self, _: &str) -> Option<f64> {
            Some(self.expert)
        }
        fn setups(&self) -> Vec<String> {
            let mut s: Vec<String> = self.cells.keys().map(|k| k.1.clone()).collect();
            s.sort();
            s.dedup();
            s
        }
    }

    /// `none` fails everywhere; `all` fails at the smallest size and walks from the middle
    /// one, tracking `all_tracking` at the largest.
    fn table(none_mid_success: f64, all_tracking: f64) -> Table {
        let mut cells = HashMap::new();
        for t in TARGETS {
            for r in 0..3 {
                let none = if r == 1 { none_mid_success } else { 0.0 };
                cells.insert(
                    (t.into(), "none".into(), r),
                    Cell {
                        success: none,
                        tracking: 1.0,
                    },
                );
                let all = if r == 0 { 0.0 } else { 1.0 };
                let tr = if r == 2 { all_tracking } else { 0.3 };
                cells.insert(
                    (t.into(), "all".into(), r),
                    Cell {
                        success: all,
                        tracking: tr,
                    },
                );
            }
        }
        Table {
            cells,
            expert: 0.12,
        }
    }

    fn find<'a>(f: &'a [Finding], claim: &str) -> &'a Finding {
        f.iter().find(|x| x.claim.starts_with(claim)).unwrap()
    }

    #[test]
    fn findings_on_a_hand_made_table() {
        let paper = table(0.0, 0.13);
        // Ours: `none` walks at the middle size (0.6) on both targets, `all` tracks 0.25.
        let ours = table(0.6, 0.25);
        let f = findings(&ours, &paper);
        assert_eq!(f.len(), 6);
        // Reproduced: every setup fails at the smallest size.
        let small = find(&f, "500K fails");
        assert_eq!(small.verdict, Verdict::Reproduced);
        assert_eq!(small.checks.len(), 4);
        // Not: `none` fails at 4 of 6 (target, size) pairs → partly; the paper's own table
        // reproduces itself.
        let none = find(&f, "No randomization");
        assert_eq!(none.verdict, Verdict::Partly);
        let failing: Vec<_> = none
            .checks
            .iter()
            .filter(|c| c.pass == Some(false))
            .collect();
        assert_eq!(failing.len(), 2);
        assert!(failing
            .iter()
            .all(|c| c.what.contains("2M") && c.ours == Some(0.6)));
        assert_eq!(
            find(&findings(&paper, &paper), "No randomization").verdict,
            Verdict::Reproduced
        );
        // Not: the best DP (all, 2M at 0.3 m/s… or 8M at 0.25) is 0.13 m/s off the expert.
        let best = find(&f, "The best DP");
        assert_eq!(best.verdict, Verdict::Not);
        assert!((best.checks[0].ours.unwrap() - 0.13).abs() < 1e-12);
        assert!((best.checks[0].paper.unwrap() - 0.01).abs() < 1e-12);
        assert!(
            best.checks[0].what.contains("all, 8M"),
            "{}",
            best.checks[0].what
        );
        // Nothing walks yet and the largest size is still missing (a study part-way): the
        // best-DP claim is untested, not failed; with every size in, it fails.
        let mut partial = table(0.0, 0.25);
        partial.cells.retain(|k, _| k.2 < 2);
        for c in partial.cells.values_mut() {
            c.success = 0.0;
        }
        assert_eq!(
            find(&findings(&partial, &paper), "The best DP").verdict,
            Verdict::Untested
        );
        let mut failing = table(0.0, 0.25);
        failing.cells.values_mut().for_each(|c| c.success = 0.0);
        assert_eq!(
            find(&findings(&failing, &paper), "The best DP").verdict,
            Verdict::Not
        );
        // Cells the table lacks (perturbations, scales, dynamics): untested, not failed.
        assert_eq!(find(&f, "Scales and init-state").verdict, Verdict::Untested);
        assert_eq!(find(&f, "Dynamics alone").verdict, Verdict::Untested);
    }
}
