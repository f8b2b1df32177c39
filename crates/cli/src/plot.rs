//! Learning-curve plots (PNG + SVG) with plotters. The font is embedded so plots render the
//! same on any machine.
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Each learning-curve panel's size in pixels.
const PANEL_WIDTH_PX: u32 = 420;
const PANEL_HEIGHT_PX: u32 = 300;

pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One panel: a title and named series of (x, y) points.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[Panel],
    cols: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (panel, area) in panels.iter().zip(areas) {
        let pts: Vec<&(f64, f64)> = panel
            .series
            .iter()
            .flat_map(|s| s.1.iter())
            .filter(|p| p.1.is_finite())
            .collect();
        if pts.is_empty() {
            continue;
        }
        let (x0, x1) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (y0, y1) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        // A flat series (say an accuracy pinned at 1.0) still gets a readable axis: ±5 % of
        // its magnitude (or ±0.05), not ±1e-6 with every tick label the same.
        let pad = if y1 - y0 > 1e-9 {
            (y1 - y0) * 0.05
        } else {
            (y0.abs() * 0.05).max(0.05)
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
            .map_err(|e| anyhow!("{e:?}"))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
        for (i, (name, data)) in panel.series.iter().enumerate() {
            let c = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    data.iter().copied().filter(|p| p.1.is_finite()),
                    c.stroke_width(stroke_width(data.len())),
                ))
                .map_err(|e| anyhow!("{e:?}"))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
        }
        if panel.series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(|e| anyhow!("{e:?}"))?;
        }
    }
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

/// Line width for a series of `points`: 2 px, or 1 px where there are more points than a
/// panel has pixels across. plotters builds a thick line's corners as miters, and on a dense
/// saw-tooth (the return falling to 0 at every checkpoint's env restart) the miter of each
/// near-vertical turn becomes a spike far past the panel, even the image
/// (plotters-rs/plotters#549); a 1 px line has no miters.
fn stroke_width(points: usize) -> u32 {
    if points > PANEL_WIDTH_PX as usize {
        1
    } else {
        2
    }
}

/// Writes `stem.png` and `stem.svg` with the panels in a grid of `cols` columns.
pub fn write_panels(stem: &Path, panels: &[Panel], cols: usize) -> Result<()> {
    register_font();
    let rows = panels.len().div_ceil(cols) as u32;
    let size = (PANEL_WIDTH_PX * cols as u32, PANEL_HEIGHT_PX * rows);
    let png = stem.with_extension("png");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        panels,
        cols,
    )?;
    let svg = stem.with_extension("svg");
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        panels,
        cols,
    )?;
    Ok(())
}

/// Learning curves of an expert run from its `metrics.jsonl`.
pub fn expert_curves(run: &Path) -> Result<std::path::PathBuf> {
    let text = std::fs::read_to_string(run.join("metrics.jsonl"))
        .map_err(|e| anyhow!("{}: {e}", run.join("metrics.jsonl").display()))?;
    let rows: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let get = |path: &[&str]| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|r| {
                let mut v = r;
                for p in path {
                    v = v.get(p)?;
                }
                Some((r.get("env_steps")?.as_f64()? / 1e6, v.as_f64()?))
            })
            .collect()
    };
    let x = "env steps (M)".to_string();
    let panels = vec![
        Panel {
            title: "mean episode return".into(),
            x_label: x.clone(),
            series: vec![("return".into(), get(&["mean_return"]))],
        },
        Panel {
            title: "episode length (s)".into(),
            x_label: x.clone(),
            series: vec![("length".into(), get(&["mean_episode_length_s"]))],
        },
        Panel {
            title: "velocity tracking error (m/s)".into(),
            x_label: x.clone(),
            series: vec![("|v − cmd|".into(), get(&["tracking_error"]))],
        },
        Panel {
            title: "rewards per step".into(),
            x_label: x.clone(),
            series: vec![
                ("style".into(), get(&["style_reward"])),
                ("task".into(), get(&["task_reward"])),
            ],
        },
        Panel {
            title: "discriminator accuracy".into(),
            x_label: x.clone(),
            // Runs from before session 33 logged only the accuracies through the noise.
            series: [
                ("expert", get(&["update", "disc_expert_accuracy"])),
                ("policy", get(&["update", "disc_policy_accuracy"])),
                (
                    "policy, no noise",
                    get(&["update", "disc_policy_accuracy_clean"]),
                ),
            ]
            .into_iter()
            .filter(|(_, points)| !points.is_empty())
            .map(|(name, points)| (name.to_string(), points))
            .collect(),
        },
        Panel {
            title: "action std / learning rate ×1000".into(),
            x_label: x,
            series: vec![
                ("std".into(), get(&["update", "action_std"])),
                (
                    "lr×1e3".into(),
                    get(&["update", "learning_rate"])
                        .into_iter()
                        .map(|(a, b)| (a, b * 1e3))
                        .collect(),
                ),
            ],
        },
    ];
    let stem = run.join("learning_curves");
    write_panels(&stem, &panels, 3)?;
    Ok(stem.with_extension("png"))
}

/// One grouped-bar panel: categories on x, one bar per group in each (values in [0, 1]).
pub struct BarPanel {
    pub title: String,
    pub categories: Vec<String>,
    /// (group name, one value per category; NaN = missing).
    pub groups: Vec<(String, Vec<f64>)>,
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[BarPanel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    let colors = [
        RGBColor(70, 110, 190),
        RGBColor(230, 140, 40),
        RGBColor(60, 160, 90),
        RGBColor(200, 60, 60),
        RGBColor(140, 90, 180),
    ];
    for (panel, area) in panels.iter().zip(areas) {
        let n = panel.categories.len().max(1);
        let g = panel.groups.len().max(1);
        let cats = panel.categories.clone();
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(40)
            .build_cartesian_2d(0f64..n as f64, 0f64..1.05f64)
            .map_err(|e| anyhow!("{e:?}"))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(WHITE)
            .y_labels(6)
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|x| {
                let k = (x - 0.5).round();
                if (x - 0.5 - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < cats.len() {
                    cats[k as usize].clone()
                } else {
                    String::new()
                }
            })
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
        let w = 0.8 / g as f64;
        for (gi, (name, vals)) in panel.groups.iter().enumerate() {
            let c = colors[gi % colors.len()];
            chart
                .draw_series(vals.iter().enumerate().filter(|(_, v)| v.is_finite()).map(
                    |(k, v)| {
                        let x0 = k as f64 + 0.1 + gi as f64 * w;
                        Rectangle::new([(x0, 0.0), (x0 + w * 0.9, v.clamp(0.0, 1.05))], c.filled())
                    },
                ))
                .map_err(|e| anyhow!("{e:?}"))?
                .label(name.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], c.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
    }
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

/// Writes `stem.png` and `stem.svg` with the bar panels stacked vertically.
pub fn write_bars(stem: &Path, panels: &[BarPanel]) -> Result<()> {
    register_font();
    let h = 280 * panels.len() as u32;
    let png = stem.with_extension("png");
    draw_bars(
        BitMapBackend::new(&png, (1100, h)).into_drawing_area(),
        panels,
    )?;
    let svg = stem.with_extension("svg");
    draw_bars(SVGBackend::new(&svg, (1100, h)).into_drawing_area(), panels)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A training log's return as plotted: a dense saw-tooth (climbing for 99 iterations,
    /// back to 0 at each checkpoint's env restart). Nothing may be drawn in the image's top
    /// rows, above the panel's caption: with 2 px lines the miter spikes reached them.
    #[test]
    fn dense_saw_tooth_stays_inside_its_panel() {
        let pts: Vec<(f64, f64)> = (0..2100)
            .map(|i| (i as f64 * 0.006, (i % 100) as f64 * 0.3))
            .collect();
        let panels = [Panel {
            title: "mean episode return".into(),
            x_label: "env steps (M)".into(),
            series: vec![("return".into(), pts)],
        }];
        register_font();
        let (w, h) = (PANEL_WIDTH_PX, PANEL_HEIGHT_PX);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        draw(
            BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area(),
            &panels,
            1,
        )
        .unwrap();
        let top_rows = &buf[..(w * 4 * 3) as usize];
        let drawn = top_rows.chunks(3).filter(|p| p != &[255, 255, 255]).count();
        assert_eq!(drawn, 0, "{drawn} pixels drawn in the image's top 4 rows");
        // The line itself is there.
        assert!(
            buf.chunks(3).any(|p| p[2] > 200 && p[0] < 60),
            "no blue line drawn"
        );
    }
}
