//! The study's report in the paper's layout (Figs. 2–3 tables; Tables 3 and 5): per target,
//! rows size × metric, columns the collection setups, each cell "ours ± std" with the paper's
//! published value beside it; the expert baseline; and normalized scores for the plots
//! (success, inverted tracking, inverted smoothness; higher is better).
use crate::study::CellResult;
use serde::Deserialize;
use std::collections::BTreeMap;

pub mod comparison;

const PAPER_TOML: &str = include_str!("../../data/paper_results.toml");

pub const METRICS: [(&str, &str); 3] = [
    ("success_rate", "Success rate"),
    ("tracking", "Tracking lin. vel."),
    ("smoothness", "Smoothness"),
];

/// The paper's column titles.
pub fn setup_title(setup: &str) -> &str {
    match setup {
        "none" => "No rand.",
        "dynamics" => "Dynamics rand.",
        "perturbations" => "Perturbations",
        "terrain" => "Terrain",
        "scales" => "3 Scales",
        "init-state" => "Init. State rand.",
        "terrain+perturbations" => "Terrain + Perturb.",
        "all" => "All",
        other => other,
    }
}

#[derive(Deserialize)]
struct PaperFile {
    citation: String,
    setups: Vec<String>,
    #[serde(flatten)]
    targets: BTreeMap<String, BTreeMap<String, toml::Value>>,
}

/// The published numbers (kept in `crates/eval/data/paper_results.toml` with the citation).
pub struct Paper {
    pub citation: String,
    setups: Vec<String>,
    targets: BTreeMap<String, BTreeMap<String, toml::Value>>,
    /// A study's size label → the paper's size it stands for (`with_sizes`).
    aliases: BTreeMap<String, String>,
}

impl Paper {
    pub fn load() -> Paper {
        let f: PaperFile = toml::from_str(PAPER_TOML).expect("embedded paper_results.toml");
        Paper {
            citation: f.citation,
            setups: f.setups,
            targets: f.targets,
            aliases: BTreeMap::new(),
        }
    }

    /// The paper's numbers looked up under a study's size labels (e.g. `25K` → `500K`).
    pub fn with_sizes(mut self, aliases: &BTreeMap<String, String>) -> Paper {
        self.aliases = aliases.clone();
        self
    }

    /// The paper's size a study's size label stands for, if any.
    pub fn paper_size<'a>(&'a self, size: &'a str) -> Option<&'a str> {
        if let Some(p) = self.aliases.get(size) {
            return Some(p);
        }
        crate::compare::PAPER_SIZES.contains(&size).then_some(size)
    }

    /// The published (mean, std) of a DP cell under the paper's own size label.
    pub fn published(
        &self,
        target: &str,
        setup: &str,
        size: &str,
        metric: &str,
    ) -> Option<(f64, f64)> {
        let k = self.setups.iter().position(|s| s == setup)?;
        let row = self
            .targets
            .get(target)?
            .get(size)?
            .get(metric)?
            .as_array()?;
        pair(row.get(k)?)
    }

    /// (mean, std) for a DP cell, or the expert when `setup`/`size` are `None`; `None` where
    /// the paper has no such cell (other sizes or setups).
    pub fn value(
        &self,
        target: &str,
        setup: Option<&str>,
        size: Option<&str>,
        metric: &str,
    ) -> Option<(f64, f64)> {
        match (setup, size) {
            (Some(setup), Some(size)) => {
                self.published(target, setup, self.paper_size(size)?, metric)
            }
            _ => pair(self.targets.get(target)?.get("expert")?.get(metric)?),
        }
    }
}

fn pair(v: &toml::Value) -> Option<(f64, f64)> {
    let a = v.as_array()?;
    Some((a.first()?.as_float()?, a.get(1)?.as_float()?))
}

fn metric_of(c: &CellResult, metric: &str) -> (f64, f64) {
    let s = &c.summary;
    match metric {
        "success_rate" => (s.success_rate, s.success_rate_std),
        "tracking" => (s.tracking, s.tracking_std),
        _ => (s.smoothness, s.smoothness_std),
    }
}

fn fmt_pair(v: (f64, f64)) -> String {
    format!("{:.2} ± {:.2}", v.0, v.1)
}

/// Setups and sizes of a target's DP cells, in first-seen order.
pub fn axes(cells: &[CellResult], target: &str) -> (Vec<String>, Vec<String>) {
    let (mut setups, mut sizes) = (Vec::new(), Vec::new());
    for c in cells.iter().filter(|c| c.target == target) {
        if let (Some(st), Some(sz)) = (&c.setup, &c.size) {
            if !setups.contains(st) {
                setups.push(st.clone());
            }
            if !sizes.contains(sz) {
                sizes.push(sz.clone());
            }
        }
    }
    (setups, sizes)
}

fn find<'a>(
    cells: &'a [CellResult],
    target: &str,
    setup: &str,
    size: &str,
) -> Option<&'a CellResult> {
    cells.iter().find(|c| {
        c.target == target && c.setup.as_deref() == Some(setup) && c.size.as_deref() == Some(size)
    })
}

fn expert<'a>(cells: &'a [CellResult], target: &str) -> Option<&'a CellResult> {
    cells
        .iter()
        .find(|c| c.target == target && c.setup.is_none())
}

/// Text of one table cell: ours, then the paper's value in parentheses.
fn cell_text(
    paper: &Paper,
    c: Option<&CellResult>,
    target: &str,
    setup: Option<&str>,
    size: Option<&str>,
    metric: &str,
) -> String {
    let ours = c
        .map(|c| fmt_pair(metric_of(c, metric)))
        .unwrap_or_else(|| "—".into());
    match paper.value(target, setup, size, metric) {
        Some(p) => format!("{ours} ({})", fmt_pair(p)),
        None => ours,
    }
}

/// The Markdown report: both targets' tables and the expert baselines.
pub fn markdown(study: &str, cells: &[CellResult], paper: &Paper) -> String {
    let mut out = format!(
        "# Study `{study}`\n\nEach cell: ours mean ± std over seeds (the paper's value in parentheses, {}). \
         Success rate: higher is better; tracking (m/s) and smoothness: lower is better.\n",
        paper.citation
    );
    for target in ["flat", "randomized"] {
        let (setups, sizes) = axes(cells, target);
        if setups.is_empty() && expert(cells, target).is_none() {
            continue;
        }
        out += &format!("\n## {target} target\n\n");
        if !setups.is_empty() {
            out += "| Dataset | Metric |";
            for s in &setups {
                out += &format!(" {} |", setup_title(s));
            }
            out += "\n|---|---|";
            out += &"---|".repeat(setups.len());
            out += "\n";
            for size in &sizes {
                for (k, (m, title)) in METRICS.iter().enumerate() {
                    let lead = if k == 0 {
                        format!("**{size}**")
                    } else {
                        String::new()
                    };
                    out += &format!("| {lead} | {title} |");
                    for s in &setups {
                        let c = find(cells, target, s, size);
                        out +=
                            &format!(" {} |", cell_text(paper, c, target, Some(s), Some(size), m));
                    }
                    out += "\n";
                }
            }
        }
        out += &format!("\n**Expert (source RL policy) on the {target} target**\n\n| Metric | Ours (paper) |\n|---|---|\n");
        let e = expert(cells, target);
        for (m, title) in METRICS {
            out += &format!(
                "| {title} | {} |\n",
                cell_text(paper, e, target, None, None, m)
            );
        }
    }
    out
}

fn tex_escape(s: &str) -> String {
    s.replace('+', "$+$")
        .replace('%', "\\%")
        .replace('_', "\\_")
}

/// LaTeX tabulars in the paper's layout (one per target, then the expert baselines).
pub fn latex(cells: &[CellResult], paper: &Paper) -> String {
    let mut out = format!(
        "% drdp report; paper values in parentheses ({})\n",
        paper.citation
    );
    for target in ["flat", "randomized"] {
        let (setups, sizes) = axes(cells, target);
        if !setups.is_empty() {
            out += &format!("% {target} target\n\\begin{{tabular}}{{c c {}}}\n\\hline\n\\textbf{{Dataset}} & \\textbf{{Metric}}", "c ".repeat(setups.len()));
            for s in &setups {
                out += &format!(" & \\textbf{{{}}}", tex_escape(setup_title(s)));
            }
            out += " \\\\\n\\hline\n";
            for size in &sizes {
                for (k, (m, title)) in METRICS.iter().enumerate() {
                    let lead = if k == 0 {
                        format!("\\multirow{{3}}{{*}}{{\\textbf{{{size}}}}}")
                    } else {
                        String::new()
                    };
                    out += &format!("{lead} & {title}");
                    for s in &setups {
                        let c = find(cells, target, s, size);
                        out += &format!(
                            " & {}",
                            cell_text(paper, c, target, Some(s), Some(size), m)
                                .replace('±', "$\\pm$")
                        );
                    }
                    out += " \\\\\n";
                }
                out += "\\hline\n";
            }
            out += "\\end{tabular}\n\n";
        }
        if let Some(e) = expert(cells, target) {
            out +=
                &format!("% expert on the {target} target\n\\begin{{tabular}}{{c c c}}\n\\hline\n");
            for (k, (m, title)) in METRICS.iter().enumerate() {
                let lead = if k == 0 {
                    "\\multirow{3}{*}{\\textbf{Baseline}}"
                } else {
                    ""
                };
                out += &format!(
                    "{lead} & {title} & {} \\\\\n",
                    cell_text(paper, Some(e), target, None, None, m).replace('±', "$\\pm$")
                );
            }
            out += "\\hline\n\\end{tabular}\n\n";
        }
    }
    out
}

/// Long-format CSV: target, setup, size, metric, ours (mean, std, seeds), paper (mean, std).
pub fn csv(cells: &[CellResult], paper: &Paper) -> String {
    let mut out =
        String::from("target,policy,setup,size,metric,mean,std,seeds,paper_mean,paper_std\n");
    for c in cells {
        for (m, _) in METRICS {
            let (v, s) = metric_of(c, m);
            let p = paper.value(&c.target, c.setup.as_deref(), c.size.as_deref(), m);
            out += &format!(
                "{},{},{},{},{m},{v},{s},{},{},{}\n",
                c.target,
                if c.setup.is_some() { "dp" } else { "expert" },
                c.setup.as_deref().unwrap_or(""),
                c.size.as_deref().unwrap_or(""),
                c.seeds,
                p.map(|p| p.0.to_string()).unwrap_or_default(),
                p.map(|p| p.1.to_string()).unwrap_or_default(),
            );
        }
    }
    out
}

/// Normalized scores of a target's DP cells, higher is better, in [0, 1]: success as is;
/// tracking and smoothness inverted and min–max scaled over the target's cells (the paper's
/// "normalized performance" plots).
#[derive(Debug, Clone, PartialEq)]
pub struct Normalized {
    pub setup: String,
    pub size: String,
    pub success: f64,
    pub tracking: f64,
    pub smoothness: f64,
}

pub fn normalized(cells: &[CellResult], target: &str) -> Vec<Normalized> {
    let dp: Vec<&CellResult> = cells
        .iter()
        .filter(|c| c.target == target && c.setup.is_some())
        .collect();
    let inv = |xs: Vec<f64>| -> Vec<f64> {
        let lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        xs.iter()
            .map(|x| if hi > lo { (hi - x) / (hi - lo) } else { 1.0 })
            .collect()
    };
    let tr = inv(dp.iter().map(|c| c.summary.tracking).collect());
    let sm = inv(dp.iter().map(|c| c.summary.smoothness).collect());
    dp.iter()
        .enumerate()
        .map(|(i, c)| Normalized {
            setup: c.setup.clone().unwrap_or_default(),
            size: c.size.clone().unwrap_or_default(),
            success: c.summary.success_rate,
            tracking: tr[i],
            smoothness: sm[i],
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Summary;

    fn cell(
        target: &str,
        setup: Option<&str>,
        size: Option<&str>,
        sr: f64,
        tr: f64,
        sm: f64,
    ) -> CellResult {
        CellResult {
            target: target.into(),
            setup: setup.map(Into::into),
            size: size.map(Into::into),
            seeds: 3,
            summary: Summary {
                success_rate: sr,
                success_rate_std: 0.01,
                tracking: tr,
                tracking_std: 0.02,
                smoothness: sm,
                smoothness_std: 0.5,
            },
            successes: (sr * 300.0).round() as u64,
            episodes: 300,
            smoothness_per_step: sm / 500.0,
            smoothness_per_step_std: 0.0,
        }
    }

    fn fixture() -> Vec<CellResult> {
        vec![
            cell("flat", None, None, 1.0, 0.12, 2.9),
            cell("flat", Some("none"), Some("2M"), 0.0, 1.0, 20.0),
            cell("flat", Some("all"), Some("2M"), 1.0, 0.16, 3.1),
            cell("flat", Some("none"), Some("20K"), 0.0, 1.5, 50.0),
            cell("flat", Some("all"), Some("20K"), 0.5, 0.6, 10.0),
        ]
    }

    #[test]
    fn paper_numbers_are_where_the_tables_say() {
        let p = Paper::load();
        assert_eq!(
            p.value("flat", Some("all"), Some("2M"), "smoothness"),
            Some((3.13, 0.17))
        );
        assert_eq!(
            p.value("randomized", Some("dynamics"), Some("8M"), "success_rate"),
            Some((0.49, 0.0))
        );
        assert_eq!(
            p.value("randomized", None, None, "smoothness"),
            Some((3.45, 0.36))
        );
        assert_eq!(p.value("flat", Some("all"), Some("20K"), "tracking"), None);
    }

    #[test]
    fn markdown_table_has_the_paper_layout() {
        let md = markdown("fixture", &fixture(), &Paper::load());
        assert!(md.contains("| Dataset | Metric | No rand. | All |"), "{md}");
        // Ours, then the paper's value for the 2M/all cell.
        assert!(
            md.contains(
                "| **2M** | Success rate | 0.00 ± 0.01 (0.00 ± 0.00) | 1.00 ± 0.01 (1.00 ± 0.00) |"
            ),
            "{md}"
        );
        // A size the paper does not have: ours only.
        assert!(
            md.contains("| **20K** | Success rate | 0.00 ± 0.01 | 0.50 ± 0.01 |"),
            "{md}"
        );
        assert!(
            md.contains("| Tracking lin. vel. | 0.12 ± 0.02 (0.12 ± 0.00) |"),
            "{md}"
        );
        assert!(
            !md.contains("randomized target"),
            "no randomized cells in the fixture"
        );
    }

    #[test]
    fn latex_and_csv_carry_every_cell() {
        let cells = fixture();
        let tex = latex(&cells, &Paper::load());
        assert!(tex.contains("\\multirow{3}{*}{\\textbf{2M}} & Success rate & 0.00 $\\pm$ 0.01 (0.00 $\\pm$ 0.00)"), "{tex}");
        assert!(tex.contains("\\textbf{Baseline}"));
        let c = csv(&cells, &Paper::load());
        assert_eq!(c.lines().count(), 1 + 3 * cells.len());
        assert!(
            c.contains("flat,dp,all,2M,smoothness,3.1,0.5,3,3.13,0.17"),
            "{c}"
        );
    }

    #[test]
    fn normalized_scores_invert_tracking_and_smoothness() {
        let n = normalized(&fixture(), "flat");
        assert_eq!(n.len(), 4);
        let best = n
            .iter()
            .find(|x| x.setup == "all" && x.size == "2M")
            .unwrap();
        assert_eq!((best.tracking, best.smoothness), (1.0, 1.0));
        let worst = n
            .iter()
            .find(|x| x.setup == "none" && x.size == "20K")
            .unwrap();
        assert_eq!(
            (worst.tracking, worst.smoothness, worst.success),
            (0.0, 0.0, 0.0)
        );
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A static page (opens from disk, no scripts, no network): both targets' tables with the
/// paper's values, the expert baselines, the plots, and a video per setup where rendered.
/// `plots`: image file names beside the page; `videos`: (caption, file name).
pub fn html(
    study: &str,
    cells: &[CellResult],
    paper: &Paper,
    plots: &[String],
    videos: &[(String, String)],
) -> String {
    let mut out = format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>drdp study {s}</title>\n<style>\n\
         body{{font-family:sans-serif;margin:2em;max-width:1400px}} table{{border-collapse:collapse;margin:1em 0}}\n\
         td,th{{border:1px solid #bbb;padding:4px 8px;text-align:center;font-size:14px}} th{{background:#eef}}\n\
         td.metric{{text-align:left}} .paper{{color:#777;font-size:12px}} img{{max-width:100%}}\n\
         .videos{{display:flex;flex-wrap:wrap;gap:1em}} figure{{margin:0}}\n</style></head><body>\n\
         <h1>Study <code>{s}</code></h1>\n<p>Ours: mean ± std over seeds; grey: the paper's value ({c}). \
         Success rate: higher is better; tracking (m/s) and smoothness: lower is better.</p>\n",
        s = esc(study),
        c = esc(&paper.citation)
    );
    for target in ["flat", "randomized"] {
        let (setups, sizes) = axes(cells, target);
        if setups.is_empty() && expert(cells, target).is_none() {
            continue;
        }
        out += &format!("<h2>{target} target</h2>\n");
        if !setups.is_empty() {
            out += "<table><tr><th>Dataset</th><th>Metric</th>";
            for s in &setups {
                out += &format!("<th>{}</th>", esc(setup_title(s)));
            }
            out += "</tr>\n";
            for size in &sizes {
                for (k, (m, title)) in METRICS.iter().enumerate() {
                    out += "<tr>";
                    if k == 0 {
                        out += &format!("<th rowspan=\"3\">{}</th>", esc(size));
                    }
                    out += &format!("<td class=\"metric\">{title}</td>");
                    for s in &setups {
                        let ours = find(cells, target, s, size)
                            .map(|c| fmt_pair(metric_of(c, m)))
                            .unwrap_or_else(|| "—".into());
                        let p = paper
                            .value(target, Some(s), Some(size), m)
                            .map(|p| format!("<br><span class=\"paper\">{}</span>", fmt_pair(p)))
                            .unwrap_or_default();
                        out += &format!("<td>{ours}{p}</td>");
                    }
                    out += "</tr>\n";
                }
            }
            out += "</table>\n";
        }
        if let Some(e) = expert(cells, target) {
            out += "<table><tr><th colspan=\"2\">Expert (source RL policy)</th></tr>\n";
            for (m, title) in METRICS {
                let p = paper
                    .value(target, None, None, m)
                    .map(|p| format!("<br><span class=\"paper\">{}</span>", fmt_pair(p)))
                    .unwrap_or_default();
                out += &format!(
                    "<tr><td class=\"metric\">{title}</td><td>{}{p}</td></tr>\n",
                    fmt_pair(metric_of(e, m))
                );
            }
            out += "</table>\n";
        }
        for p in plots.iter().filter(|p| p.contains(target)) {
            out += &format!(
                "<p><img src=\"{}\" alt=\"normalized performance, {target} target\"></p>\n",
                esc(p)
            );
        }
    }
    if !videos.is_empty() {
        out += "<h2>Videos</h2>\n<div class=\"videos\">\n";
        for (caption, file) in videos {
            out += &format!(
                "<figure><video src=\"{}\" width=\"480\" controls muted loop></video><figcaption>{}</figcaption></figure>\n",
                esc(file),
                esc(caption)
            );
        }
        out += "</div>\n";
    }
    out += "</body></html>\n";
    out
}

#[cfg(test)]
mod html_tests {
    use super::*;
    use crate::metrics::Summary;

    #[test]
    fn html_page_has_tables_plots_and_videos() {
        let c = CellResult {
            target: "flat".into(),
            setup: Some("all".into()),
            size: Some("2M".into()),
            seeds: 1,
            summary: Summary {
                success_rate: 1.0,
                ..Summary::default()
            },
            ..CellResult::default()
        };
        let page = html(
            "t<1>",
            &[c],
            &Paper::load(),
            &["normalized-flat.png".into()],
            &[("all 2M".into(), "videos/all.mp4".into())],
        );
        assert!(page.starts_with("<!doctype html>"));
        assert!(page.contains("<h1>Study <code>t&lt;1&gt;</code></h1>"));
        assert!(page.contains("<th>All</th>"));
        assert!(page.contains("<td>1.00 ± 0.00<br><span class=\"paper\">1.00 ± 0.00</span></td>"));
        assert!(page.contains("<img src=\"normalized-flat.png\""));
        assert!(page.contains("<video src=\"videos/all.mp4\""));
        assert_eq!(
            page.matches("<table>").count(),
            page.matches("</table>").count()
        );
    }
}
