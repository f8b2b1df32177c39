//! Gait metrics of an evaluation (issue 16): how the policy walks, beyond whether it tracks.
//! Per episode, from each control step's foot contacts (MuJoCo's) and foot positions:
//!
//! - step frequency: touchdowns of either foot per second;
//! - stride length: distance between consecutive touchdowns of the same foot;
//! - foot clearance: per swing, the foot's highest point above the terrain minus its height
//!   above the terrain in stance (the ankle body's origin, so a flat-footed stance is 0);
//! - double-support fraction: share of steps with both feet on the ground;
//! - step-time asymmetry: |left step time − right step time| / their mean, a step's time
//!   being from the other foot's touchdown to this one's.
//!
//! A touchdown counts after at least two control steps in the air (contact chatter is not a
//! step). Episodes with fewer than two touchdowns of each foot (standing, falling at once) have no
//! gait; the summary averages the episodes that do and says how many.
use serde::{Deserialize, Serialize};

/// Control steps (at 50 Hz: 40 ms) a foot must be off the ground for its landing to count as
/// a step.
const MIN_SWING_STEPS: u32 = 2;

/// One episode's gait, accumulated step by step.
#[derive(Debug, Clone, Default)]
pub struct GaitTracker {
    time_s: f64,
    steps: u32,
    double_support: u32,
    contact: Option<[bool; 2]>,
    /// Touchdowns per foot: (time, xy).
    touchdowns: [Vec<(f64, [f64; 2])>; 2],
    /// Mean height above the terrain while in stance, per foot: (sum, count).
    stance_height: [(f64, u32); 2],
    /// Highest point above the terrain in the current swing, per foot, and the swing's
    /// length so far (control steps).
    swing_peak: [Option<f64>; 2],
    swing_steps: [u32; 2],
    swing_peaks: [Vec<f64>; 2],
}

/// The gait of an evaluation: means over the episodes that stepped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitSummary {
    /// Episodes with at least two touchdowns of each foot.
    pub walking_episodes: usize,
    pub step_frequency_hz: f64,
    pub stride_length_m: f64,
    pub foot_clearance_m: f64,
    pub double_support_fraction: f64,
    pub step_time_asymmetry: f64,
}

struct EpisodeGait {
    step_frequency_hz: f64,
    stride_length_m: f64,
    foot_clearance_m: f64,
    double_support_fraction: f64,
    step_time_asymmetry: f64,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl GaitTracker {
    /// One control step of `dt` seconds: foot contacts, foot positions and the terrain height
    /// under each foot after it.
    pub fn record(&mut self, dt: f64, contact: [bool; 2], feet: [[f64; 3]; 2], terrain: [f64; 2]) {
        self.time_s += dt;
        self.steps += 1;
        if contact[0] && contact[1] {
            self.double_support += 1;
        }
        for f in 0..2 {
            let height = feet[f][2] - terrain[f];
            let was = self.contact.map(|c| c[f]);
            if contact[f] {
                self.stance_height[f].0 += height;
                self.stance_height[f].1 += 1;
                // A touchdown ends a swing of at least MIN_SWING_STEPS: a foot that loses
                // contact for a single step (contact chatter in stance) has not stepped.
                if was == Some(false) && self.swing_steps[f] >= MIN_SWING_STEPS {
                    self.touchdowns[f].push((self.time_s, [feet[f][0], feet[f][1]]));
                    if let Some(p) = self.swing_peak[f] {
                        self.swing_peaks[f].push(p);
                    }
                }
                self.swing_peak[f] = None;
                self.swing_steps[f] = 0;
            } else if was.is_some() {
                let p = self.swing_peak[f].get_or_insert(height);
                *p = p.max(height);
                self.swing_steps[f] += 1;
            }
        }
        self.contact = Some(contact);
    }

    fn episode(&self) -> Option<EpisodeGait> {
        if self.touchdowns.iter().any(|t| t.len() < 2) || self.time_s <= 0.0 {
            return None;
        }
        let strides: Vec<f64> = self
            .touchdowns
            .iter()
            .flat_map(|t| {
                t.windows(2)
                    .map(|w| (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1]))
            })
            .collect();
        let clearances: Vec<f64> = (0..2)
            .flat_map(|f| {
                let (sum, n) = self.stance_height[f];
                let stance = if n > 0 { sum / n as f64 } else { 0.0 };
                self.swing_peaks[f].iter().map(move |p| p - stance)
            })
            .collect();
        // Step times: from the other foot's last touchdown to this foot's.
        let step_times = |f: usize| -> Vec<f64> {
            let other = &self.touchdowns[1 - f];
            self.touchdowns[f]
                .iter()
                .filter_map(|(t, _)| {
                    let prev = other.iter().rev().find(|(o, _)| o < t)?;
                    Some(t - prev.0)
                })
                .collect()
        };
        let (l, r) = (mean(&step_times(0)), mean(&step_times(1)));
        let asymmetry = match (l, r) {
            (Some(l), Some(r)) if l + r > 0.0 => (l - r).abs() / (0.5 * (l + r)),
            _ => 0.0,
        };
        let touchdowns = (self.touchdowns[0].len() + self.touchdowns[1].len()) as f64;
        Some(EpisodeGait {
            step_frequency_hz: touchdowns / self.time_s,
            stride_length_m: mean(&strides).unwrap_or(0.0),
            foot_clearance_m: mean(&clearances).unwrap_or(0.0),
            double_support_fraction: self.double_support as f64 / self.steps.max(1) as f64,
            step_time_asymmetry: asymmetry,
        })
    }
}

impl GaitSummary {
    /// The mean gait of the episodes that stepped; None when none did.
    pub fn of(trackers: &[GaitTracker]) -> Option<GaitSummary> {
        let eps: Vec<EpisodeGait> = trackers.iter().filter_map(|t| t.episode()).collect();
        let m = |f: fn(&EpisodeGait) -> f64| mean(&eps.iter().map(f).collect::<Vec<_>>());
        Some(GaitSummary {
            walking_episodes: eps.len(),
            step_frequency_hz: m(|e| e.step_frequency_hz)?,
            stride_length_m: m(|e| e.stride_length_m)?,
            foot_clearance_m: m(|e| e.foot_clearance_m)?,
            double_support_fraction: m(|e| e.double_support_fraction)?,
            step_time_asymmetry: m(|e| e.step_time_asymmetry)?,
        })
    }
}

impl std::fmt::Display for GaitSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "gait ({} walking episodes): {:.2} steps/s, stride {:.3} m, foot clearance {:.1} cm, double support {:.2}, step-time asymmetry {:.3}",
            self.walking_episodes,
            self.step_frequency_hz,
            self.stride_length_m,
            100.0 * self.foot_clearance_m,
            self.double_support_fraction,
            self.step_time_asymmetry
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made walk at 50 Hz: each foot swings 0.2 s of every 1.0 s cycle (left at 0.0,
    /// right at 0.6 — asymmetric on purpose), lifted 5 cm at mid-swing, and lands 0.6 m
    /// ahead of where it lifted.
    fn walk(seconds: f64) -> GaitTracker {
        let dt = 0.02;
        let mut g = GaitTracker::default();
        let n = (seconds / dt).round() as usize;
        for i in 1..=n {
            let t = i as f64 * dt;
            let mut contact = [true; 2];
            let mut feet = [[0.0, 0.1, 0.07], [0.0, -0.1, 0.07]];
            for (f, start) in [(0usize, 0.0f64), (1, 0.6)] {
                let cycle = (t - start).rem_euclid(1.0);
                let k = ((t - start) / 1.0).floor();
                let swinging = cycle > 1e-9 && cycle < 0.2 - 1e-9;
                contact[f] = !swinging;
                let x = if swinging {
                    k * 0.6 + 0.3
                } else if cycle >= 0.2 - 1e-9 {
                    (k + 1.0) * 0.6
                } else {
                    k * 0.6
                };
                feet[f][0] = x;
                if swinging {
                    feet[f][2] = 0.07 + 0.05 * (std::f64::consts::PI * cycle / 0.2).sin();
                }
            }
            g.record(dt, contact, feet, [0.0, 0.0]);
        }
        g
    }

    #[test]
    fn a_hand_made_walk_measures_as_built() {
        let s = GaitSummary::of(&[walk(10.0)]).unwrap();
        assert_eq!(s.walking_episodes, 1);
        // About two touchdowns a second (one per foot per 1 s cycle).
        assert!((s.step_frequency_hz - 2.0).abs() < 0.15, "{s:?}");
        assert!((s.stride_length_m - 0.6).abs() < 1e-6, "{s:?}");
        // Peak 5 cm above the 7 cm stance height (sampled at 50 Hz: within half a cm).
        assert!((s.foot_clearance_m - 0.05).abs() < 0.005, "{s:?}");
        // Two swings per second, each 9 samples of 0.02 s (the open interval (0, 0.2)):
        // 1 − 2 · 0.18 = 64 % of the steps on both feet.
        assert!((s.double_support_fraction - 0.64).abs() < 1e-9, "{s:?}");
        // Left steps take 0.4 s (right down at 0.8 → left down at 1.2), right steps 0.6 s:
        // |0.4 − 0.6| / 0.5 = 0.4.
        assert!((s.step_time_asymmetry - 0.4).abs() < 0.05, "{s:?}");
    }

    #[test]
    fn standing_has_no_gait() {
        let mut g = GaitTracker::default();
        for _ in 0..500 {
            g.record(
                0.02,
                [true; 2],
                [[0.0, 0.1, 0.07], [0.0, -0.1, 0.07]],
                [0.0; 2],
            );
        }
        assert_eq!(GaitSummary::of(&[g.clone()]), None);
        // A walking episode beside it is averaged alone.
        let s = GaitSummary::of(&[g, walk(10.0)]).unwrap();
        assert_eq!(s.walking_episodes, 1);
    }
}
