//! The report's comparison with the paper, cell by cell: how our ranking of the 8 setups agrees
//! with the paper's (Spearman per target and size), how many success rates land within ±0.1 of
//! the paper's, Wilson intervals of the pooled success rates, smoothness per step and as a
//! ratio to the expert, the paper's claims with verdicts (`compare::findings`), and the study's
//! wall time by stage kind. The statistics live in `compare`; this module lays them out.
use super::{axes, expert, find, normalized, setup_title, Paper};
use crate::compare::{self, Cell, Finding, Lookup, PAPER_SIZES, Z95};
use crate::study::{CellResult, StageTiming};
use serde::Serialize;
use std::collections::BTreeMap;

/// Our results as the claims read them: sizes by the rank of the paper size they stand for.
pub struct Ours<'a> {
    cells: &'a [CellResult],
    ranks: BTreeMap<String, usize>,
}

impl<'a> Ours<'a> {
    pub fn new(cells: &'a [CellResult], paper: &Paper) -> Ours<'a> {
        let mut ranks = BTreeMap::new();
        for c in cells {
            if let Some(size) = &c.size {
                if let Some(p) = paper.paper_size(size) {
                    if let Some(r) = PAPER_SIZES.iter().position(|x| *x == p) {
                        ranks.insert(size.clone(), r);
                    }
                }
            }
        }
        Ours { cells, ranks }
    }

    fn size_of_rank(&self, rank: usize) -> Option<&str> {
        self.ranks
            .iter()
            .find(|(_, r)| **r == rank)
            .map(|(s, _)| s.as_str())
    }
}

impl Lookup for Ours<'_> {
    fn cell(&self, target: &str, setup: &str, rank: usize) -> Option<Cell> {
        let c = find(self.cells, target, setup, self.size_of_rank(rank)?)?;
        Some(Cell {
            success: c.summary.success_rate,
            tracking: c.summary.tracking,
        })
    }
    fn expert_tracking(&self, target: &str) -> Option<f64> {
        expert(self.cells, target).map(|c| c.summary.tracking)
    }
    fn setups(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for t in ["flat", "randomized"] {
            for s in axes(self.cells, t).0 {
                if !out.contains(&s) {
                    out.push(s);
                }
            }
        }
        out
    }
}

/// The paper's tables as the claims read them.
pub struct Published<'a>(pub &'a Paper);

impl Lookup for Published<'_> {
    fn cell(&self, target: &str, setup: &str, rank: usize) -> Option<Cell> {
        let size = PAPER_SIZES.get(rank)?;
        Some(Cell {
            success: self.0.published(target, setup, size, "success_rate")?.0,
            tracking: self.0.published(target, setup, size, "tracking")?.0,
        })
    }
    fn expert_tracking(&self, target: &str) -> Option<f64> {
        self.0.value(target, None, None, "tracking").map(|v| v.0)
    }
    fn setups(&self) -> Vec<String> {
        self.0.setups.clone()
    }
}

/// Agreement of our 8 setups with the paper's at one (target, size).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankAgreement {
    pub target: String,
    pub size: String,
    pub paper_size: String,
    /// Setups compared (those in both tables).
    pub setups: usize,
    /// Spearman's ρ (ties averaged) on success rate; `None` when either side is constant.
    pub spearman_success: Option<f64>,
    /// … on normalized performance: the mean of success, inverted tracking and inverted
    /// smoothness, each min–max scaled over the target's cells of its own table.
    pub spearman_normalized: Option<f64>,
    /// Setups whose success rate is within ±0.1 of the paper's.
    pub within_0_1: usize,
}

/// Everything the comparison section shows, also written as `comparison.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub rank_agreement: Vec<RankAgreement>,
    pub findings: Vec<Finding>,
}

/// The mean of a cell's three normalized scores (the paper's "normalized performance").
fn performance(n: &super::Normalized) -> f64 {
    (n.success + n.tracking + n.smoothness) / 3.0
}

/// The paper's cells of a target as `CellResult`s (for the same normalization as ours).
fn paper_cells(paper: &Paper, target: &str) -> Vec<CellResult> {
    let mut out = Vec::new();
    for size in PAPER_SIZES {
        for setup in &paper.setups {
            let v = |m: &str| paper.published(target, setup, size, m);
            if let (Some(sr), Some(tr), Some(sm)) =
                (v("success_rate"), v("tracking"), v("smoothness"))
            {
                out.push(CellResult {
                    target: target.into(),
                    setup: Some(setup.clone()),
                    size: Some(size.into()),
                    seeds: 3,
                    summary: crate::metrics::Summary {
                        success_rate: sr.0,
                        tracking: tr.0,
                        smoothness: sm.0,
                        ..Default::default()
                    },
                    ..Default::default()
                });
            }
        }
    }
    out
}

/// The comparison, or `None` when none of the study's sizes stands for a paper size.
pub fn comparison(cells: &[CellResult], paper: &Paper) -> Option<Comparison> {
    let ours = Ours::new(cells, paper);
    if ours.ranks.is_empty() {
        return None;
    }
    let mut rank_agreement = Vec::new();
    for target in ["flat", "randomized"] {
        let (setups, sizes) = axes(cells, target);
        let our_norm = normalized(cells, target);
        let paper_norm = normalized(&paper_cells(paper, target), target);
        for size in &sizes {
            let Some(psize) = paper.paper_size(size) else {
                continue;
            };
            let (mut a_sr, mut b_sr, mut a_np, mut b_np) = (vec![], vec![], vec![], vec![]);
            let mut within = 0;
            for s in &setups {
                let (Some(c), Some(p)) = (
                    find(cells, target, s, size),
                    paper.published(target, s, psize, "success_rate"),
                ) else {
                    continue;
                };
                a_sr.push(c.summary.success_rate);
                b_sr.push(p.0);
                if (c.summary.success_rate - p.0).abs() <= 0.1 + 1e-9 {
                    within += 1;
                }
                let pick = |v: &[super::Normalized], sz: &str| {
                    v.iter()
                        .find(|n| &n.setup == s && n.size == sz)
                        .map(performance)
                };
                if let (Some(x), Some(y)) = (pick(&our_norm, size), pick(&paper_norm, psize)) {
                    a_np.push(x);
                    b_np.push(y);
                }
            }
            if a_sr.is_empty() {
                continue;
            }
            rank_agreement.push(RankAgreement {
                target: target.into(),
                size: size.clone(),
                paper_size: psize.into(),
                setups: a_sr.len(),
                spearman_success: compare::spearman(&a_sr, &b_sr),
                spearman_normalized: compare::spearman(&a_np, &b_np),
                within_0_1: within,
            });
        }
    }
    Some(Comparison {
        rank_agreement,
        findings: compare::findings(&ours, &Published(paper)),
    })
}

fn rho(r: Option<f64>) -> String {
    r.map_or("n/a (a side is constant)".into(), |r| format!("{r:+.2}"))
}

fn num(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.2}"))
}

/// Wilson 95 % interval of a cell's pooled success rate.
pub fn interval(c: &CellResult) -> (f64, f64) {
    compare::wilson(c.successes, c.episodes, Z95)
}

/// The comparison section of report.md (empty when no size maps to the paper's).
pub fn markdown(cells: &[CellResult], paper: &Paper, timings: &[StageTiming]) -> String {
    let mut out = String::new();
    if let Some(cmp) = comparison(cells, paper) {
        out += "\n## Compared with the paper\n\n";
        let map: Vec<String> = cmp
            .rank_agreement
            .iter()
            .filter(|r| r.target == "flat")
            .map(|r| format!("{} ≙ {}", r.size, r.paper_size))
            .collect();
        out += &format!(
            "Sizes are matched by rank ({}). ρ: Spearman's rank correlation of the setups' values \
             (ties averaged); normalized performance: the mean of success, inverted tracking and \
             inverted smoothness, each min–max scaled over its own table's cells of the target.\n\n",
            map.join(", ")
        );
        out += "| Target | Size (paper) | Setups | ρ success | ρ normalized performance | Success within ±0.1 of the paper |\n|---|---|---|---|---|---|\n";
        for r in &cmp.rank_agreement {
            out += &format!(
                "| {} | {} ({}) | {} | {} | {} | {} of {} |\n",
                r.target,
                r.size,
                r.paper_size,
                r.setups,
                rho(r.spearman_success),
                rho(r.spearman_normalized),
                r.within_0_1,
                r.setups
            );
        }
        out += "\n### Findings\n\nEach of the paper's claims, checked on our cells (verdict: every check passes → *reproduced*, some → *partly*, none → *not*; a missing cell → *untested*). ✓/✗: our value meets the rule or not; the paper's value in parentheses.\n\n| Claim | Verdict | Rule | Numbers |\n|---|---|---|---|\n";
        for f in &cmp.findings {
            let nums: Vec<String> = f
                .checks
                .iter()
                .map(|c| {
                    let mark = match c.pass {
                        Some(true) => "✓",
                        Some(false) => "✗",
                        None => "?",
                    };
                    format!("{}: {} ({}) {mark}", c.what, num(c.ours), num(c.paper))
                })
                .collect();
            out += &format!(
                "| {} | **{}** | {} | {} |\n",
                f.claim,
                f.verdict.word(),
                f.rule,
                nums.join("; ")
            );
        }
    }
    out += &intervals_and_smoothness(cells, paper);
    out += &timing_markdown(timings);
    out
}

/// A table with a row per size and a column per setup; `text` writes one cell.
fn setup_table(
    cells: &[CellResult],
    target: &str,
    (setups, sizes): (&[String], &[String]),
    text: impl Fn(&CellResult, &str, &str) -> String,
) -> String {
    let mut out = String::from("| Size |");
    for s in setups {
        out += &format!(" {} |", setup_title(s));
    }
    out += &format!("\n|---|{}\n", "---|".repeat(setups.len()));
    for size in sizes {
        out += &format!("| {size} |");
        for s in setups {
            let t = find(cells, target, s, size).map_or("—".into(), |c| text(c, s, size));
            out += &format!(" {t} |");
        }
        out += "\n";
    }
    out
}

/// Per target: success with its Wilson interval, and smoothness per step and relative to the
/// expert (ours and the paper's), for every DP cell.
fn intervals_and_smoothness(cells: &[CellResult], paper: &Paper) -> String {
    let mut out = String::new();
    for target in ["flat", "randomized"] {
        let (setups, sizes) = axes(cells, target);
        if setups.is_empty() {
            continue;
        }
        out += &format!(
            "\n### {target} target: success rate with its Wilson 95 % interval (pooled over seeds × episodes; the paper's in parentheses)\n\n"
        );
        out += &setup_table(cells, target, (&setups, &sizes), |c, s, size| {
            let (lo, hi) = interval(c);
            let p = paper
                .value(target, Some(s), Some(size), "success_rate")
                .map(|p| format!(" ({:.2})", p.0))
                .unwrap_or_default();
            format!(
                "{:.2} [{lo:.2}, {hi:.2}] {}/{}{p}",
                c.summary.success_rate, c.successes, c.episodes
            )
        });
        let e = expert(cells, target);
        let e_sum = e.map(|e| e.summary.smoothness);
        let e_step = e.map(|e| e.smoothness_per_step);
        let p_e = paper.value(target, None, None, "smoothness").map(|p| p.0);
        out += &format!(
            "\n### {target} target: smoothness per control step run (mean ± std over seeds), and relative to the expert\n\n\
             Expert: {} per step, {} per episode. Each cell: per step; ×sum ratio / ×per-step ratio to our expert; \
             the paper's ×sum ratio to its expert (its walking DPs: ×1.0–1.3).\n\n",
            num(e_step),
            e_sum.map_or("—".into(), |v| format!("{v:.1}"))
        );
        let ratio = |a: f64, b: Option<f64>| {
            b.filter(|b| *b > 0.0)
                .map_or("—".into(), |b| format!("×{:.2}", a / b))
        };
        out += &setup_table(cells, target, (&setups, &sizes), |c, s, size| {
            let p = paper
                .value(target, Some(s), Some(size), "smoothness")
                .map(|p| format!("; paper {}", ratio(p.0, p_e)))
                .unwrap_or_default();
            format!(
                "{:.3} ± {:.3}; {} / {}{p}",
                c.smoothness_per_step,
                c.smoothness_per_step_std,
                ratio(c.summary.smoothness, e_sum),
                ratio(c.smoothness_per_step, e_step)
            )
        });
    }
    out
}

/// Wall time by stage kind, and collection speed per setup. A stage that ran more than once
/// (redone on another machine after its outputs were lost) counts once, its last run.
pub fn timing_markdown(timings: &[StageTiming]) -> String {
    if timings.is_empty() {
        return String::new();
    }
    let mut last: Vec<&StageTiming> = Vec::new();
    for t in timings {
        match last.iter_mut().find(|x| x.stage == t.stage) {
            Some(x) => *x = t,
            None => last.push(t),
        }
    }
    let timings: Vec<StageTiming> = last.into_iter().cloned().collect();
    let timings = &timings[..];
    let total: f64 = timings.iter().map(|t| t.seconds).sum();
    let mut out = format!(
        "\n## Wall time\n\nFrom the study's `timings.jsonl` ({} stages, {:.2} h in all; stages that ran \
         {} at a time).\n\n| Stage kind | Stages | Total (min) | Share | Mean (s) | Max (s) |\n|---|---|---|---|---|---|\n",
        timings.len(),
        total / 3600.0,
        timings.iter().map(|t| t.jobs).max().unwrap_or(1)
    );
    for kind in ["collect", "train", "eval"] {
        let v: Vec<f64> = timings
            .iter()
            .filter(|t| t.kind == kind)
            .map(|t| t.seconds)
            .collect();
        if v.is_empty() {
            continue;
        }
        let sum: f64 = v.iter().sum();
        out += &format!(
            "| {kind} | {} | {:.1} | {:.0} % | {:.1} | {:.1} |\n",
            v.len(),
            sum / 60.0,
            100.0 * sum / total.max(1e-9),
            sum / v.len() as f64,
            v.iter().cloned().fold(0.0, f64::max)
        );
    }
    // Collection speed per setup: the stage label is "collect <setup>-<size>".
    let mut per_setup: Vec<(String, u64, f64)> = Vec::new();
    for t in timings.iter().filter(|t| t.kind == "collect") {
        let Some(n) = t.transitions else { continue };
        let id = t.stage.trim_start_matches("collect ");
        let setup = id.rsplit_once('-').map_or(id, |(s, _)| s).to_string();
        match per_setup.iter_mut().find(|(s, _, _)| *s == setup) {
            Some(e) => {
                e.1 += n;
                e.2 += t.seconds;
            }
            None => per_setup.push((setup, n, t.seconds)),
        }
    }
    if !per_setup.is_empty() {
        out += "\n| Setup | Transitions collected | Seconds | Transitions/s |\n|---|---|---|---|\n";
        for (s, n, sec) in per_setup {
            out += &format!(
                "| {} | {n} | {sec:.0} | {:.0} |\n",
                setup_title(&s),
                n as f64 / sec.max(1e-9)
            );
        }
    }
    out
}

/// The comparison as LaTeX (rank agreement and findings), for report.tex.
pub fn latex(cells: &[CellResult], paper: &Paper) -> String {
    let Some(cmp) = comparison(cells, paper) else {
        return String::new();
    };
    let mut out = String::from(
        "% rank agreement with the paper\n\\begin{tabular}{l l c c c}\n\\hline\n\\textbf{Target} & \\textbf{Size (paper)} & $\\rho$ \\textbf{success} & $\\rho$ \\textbf{norm. perf.} & \\textbf{within $\\pm$0.1} \\\\\n\\hline\n",
    );
    let r = |x: Option<f64>| x.map_or("n/a".into(), |x| format!("{x:+.2}"));
    for a in &cmp.rank_agreement {
        out += &format!(
            "{} & {} ({}) & {} & {} & {}/{} \\\\\n",
            a.target,
            a.size,
            a.paper_size,
            r(a.spearman_success),
            r(a.spearman_normalized),
            a.within_0_1,
            a.setups
        );
    }
    out += "\\hline\n\\end{tabular}\n\n% findings\n\\begin{tabular}{p{0.6\\linewidth} l}\n\\hline\n\\textbf{Claim} & \\textbf{Verdict} \\\\\n\\hline\n";
    for f in &cmp.findings {
        out += &format!(
            "{} & {} \\\\\n",
            super::tex_escape(f.claim).replace('≥', "$\\geq$"),
            f.verdict.word()
        );
    }
    out += "\\hline\n\\end{tabular}\n";
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Summary;

    fn cell(target: &str, setup: Option<&str>, size: Option<&str>, sr: f64, tr: f64) -> CellResult {
        CellResult {
            target: target.into(),
            setup: setup.map(Into::into),
            size: size.map(Into::into),
            seeds: 3,
            summary: Summary {
                success_rate: sr,
                tracking: tr,
                smoothness: 150.0,
                ..Summary::default()
            },
            successes: (sr * 300.0).round() as u64,
            episodes: 300,
            smoothness_per_step: if sr > 0.5 { 0.3 } else { 1.2 },
            smoothness_per_step_std: 0.01,
        }
    }

    /// A scaled study of 3 setups at 2 sizes standing for the paper's 500K and 2M.
    fn study() -> (Vec<CellResult>, Paper) {
        let mut cells = vec![
            cell("flat", None, None, 1.0, 0.13),
            cell("randomized", None, None, 0.99, 0.18),
        ];
        for t in ["flat", "randomized"] {
            for (size, ok) in [("25K", 0.0), ("100K", 1.0)] {
                cells.push(cell(t, Some("none"), Some(size), 0.0, 1.0));
                cells.push(cell(t, Some("perturbations"), Some(size), 0.5 * ok, 0.4));
                cells.push(cell(t, Some("all"), Some(size), ok, 0.15));
            }
        }
        let map = [("25K", "500K"), ("100K", "2M")]
            .into_iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        (cells, Paper::load().with_sizes(&map))
    }

    #[test]
    fn ranks_intervals_and_findings_against_the_paper() {
        let (cells, paper) = study();
        let cmp = comparison(&cells, &paper).unwrap();
        assert_eq!(cmp.rank_agreement.len(), 4);
        let r = cmp
            .rank_agreement
            .iter()
            .find(|r| r.target == "flat" && r.size == "100K")
            .unwrap();
        assert_eq!((r.paper_size.as_str(), r.setups), ("2M", 3));
        // Ours (0, 0.5, 1) vs the paper's flat 2M (none 0.0, perturbations 1.0, all 1.0):
        // ranks (1, 2, 3) vs (1, 2.5, 2.5) → ρ = 1.5 / √(2 · 1.5) = 0.866.
        let rho = r.spearman_success.unwrap();
        assert!((rho - 1.5 / 3f64.sqrt()).abs() < 1e-12, "{rho}");
        // Within ±0.1 of the paper: none (0 vs 0) and all (1 vs 1), not perturbations.
        assert_eq!(r.within_0_1, 2);
        // At 500K every paper success on the flat target but one is 0: ours is constant.
        let small = cmp
            .rank_agreement
            .iter()
            .find(|r| r.target == "flat" && r.size == "25K")
            .unwrap();
        assert_eq!(small.spearman_success, None);
        assert_eq!(small.within_0_1, 3);
        let md = markdown(&cells, &paper, &[]);
        assert!(
            md.contains("Sizes are matched by rank (25K ≙ 500K, 100K ≙ 2M)"),
            "{md}"
        );
        assert!(md.contains("| flat | 100K (2M) | 3 | +0.87 |"), "{md}");
        assert!(
            md.contains("| flat | 25K (500K) | 3 | n/a (a side is constant) |"),
            "{md}"
        );
        // The 500K claim is tested on our 3 setups and holds; 'scales need 8M' lacks cells.
        assert!(
            md.contains("| 500K fails for every setup | **reproduced** |"),
            "{md}"
        );
        assert!(
            md.contains("| Scales and init-state need 8M | **untested** |"),
            "{md}"
        );
        // Wilson: 150 of 300 → [0.44, 0.56]; the paper's 1.00 beside it.
        assert!(md.contains(" 0.50 [0.44, 0.56] 150/300 (1.00) |"), "{md}");
        // Smoothness: per step, then the ratios to the expert (sum and per step).
        assert!(
            md.contains(" 0.300 ± 0.010; ×1.00 / ×1.00; paper ×1.08 |"),
            "{md}"
        );
        let tex = latex(&cells, &paper);
        assert!(tex.contains("flat & 100K (2M) & +0.87 &"), "{tex}");
    }

    #[test]
    fn wall_time_by_stage_kind_and_collection_speed_per_setup() {
        let t = |stage: &str, kind: &str, s: f64, n: Option<u64>| StageTiming {
            stage: stage.into(),
            kind: kind.into(),
            seconds: s,
            jobs: 2,
            drdp: "abc".into(),
            transitions: n,
        };
        let md = timing_markdown(&[
            t(
                "collect terrain+perturbations-40K",
                "collect",
                20.0,
                Some(40_000),
            ),
            t(
                "collect terrain+perturbations-160K",
                "collect",
                60.0,
                Some(160_000),
            ),
            t("train all-40K-s1", "train", 100.0, None),
            t("eval all-40K-s1-flat", "eval", 50.0, None),
            // Redone later: only this run counts.
            t("eval all-40K-s1-flat", "eval", 20.0, None),
        ]);
        assert!(
            md.contains("| collect | 2 | 1.3 | 40 % | 40.0 | 60.0 |"),
            "{md}"
        );
        assert!(md.contains("| train | 1 | 1.7 | 50 % |"), "{md}");
        assert!(
            md.contains("| Terrain + Perturb. | 200000 | 80 | 2500 |"),
            "{md}"
        );
        assert!(timing_markdown(&[]).is_empty());
    }
}
