//! PPO's per-step reward from the env's terms and the discriminator's style reward (SPEC §3,
//! paper eq. 3): style and task blended by `task_lerp` (style alone without AMP: the task),
//! the regularization added, scaled, optionally clipped at 0, and — for a time-out, which is
//! not a failure — bootstrapped with the value of the state reached.
use drdp_sim::RewardTerms;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardMix {
    /// Whether the style reward takes part (AMP on).
    pub amp: bool,
    /// Weight of the task reward against style: (1 − λ)·style + λ·task.
    pub task_lerp: f32,
    pub scale: f32,
    /// Clip the step reward at 0 (rsl_rl's `only_positive_rewards`).
    pub only_positive: bool,
    pub gamma: f32,
}

impl RewardMix {
    /// The blend in force after checkpoint `iteration` (a curriculum stage may change λ).
    pub fn at(cfg: &crate::config::ExpertConfig, iteration: usize) -> RewardMix {
        RewardMix {
            amp: cfg.amp.enabled,
            task_lerp: cfg.task_lerp_at(iteration) as f32,
            scale: cfg.ppo.reward_scale as f32,
            only_positive: cfg.ppo.only_positive_rewards,
            gamma: cfg.ppo.gamma as f32,
        }
    }

    /// The reward of one step.
    pub fn step(&self, terms: &RewardTerms, style: f32) -> f32 {
        let task = terms.task();
        let mixed = if self.amp {
            (1.0 - self.task_lerp) * style + self.task_lerp * task
        } else {
            task
        };
        let total = mixed + terms.regularization();
        self.scale
            * if self.only_positive {
                total.max(0.0)
            } else {
                total
            }
    }

    /// The reward of a step that ended in a time-out, whose state reached has value `v`.
    pub fn bootstrapped(&self, reward: f32, v: f32) -> f32 {
        reward + self.gamma * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terms() -> RewardTerms {
        RewardTerms {
            tracking_lin_vel: 0.8,
            tracking_ang_vel: 0.4,
            dof_pos_limits: -0.25,
            dof_vel: -0.125,
            dof_acc: -0.0625,
            base_orientation: -0.5,
            action_rate: -0.0625,
            feet_air_time: 0.25,
            gait_contact: 0.25,
            gait_joint_reference: 0.25,
            joint_deviation: -0.125,
            feet_swing_height: 0.0,
        }
    }

    #[test]
    fn the_mix_on_hand_computed_values() {
        let t = terms();
        // task 1.2, regularization −0.25 − 0.125 − 0.0625 − 0.5 − 0.0625 + 0.25 + 0.25 + 0.25
        // − 0.125 = −0.375.
        assert!((t.task() - 1.2).abs() < 1e-6);
        assert!((t.regularization() + 0.375).abs() < 1e-6);
        assert!((t.total() - 0.825).abs() < 1e-6);
        let mix = RewardMix {
            amp: true,
            task_lerp: 0.25,
            scale: 2.0,
            only_positive: false,
            gamma: 0.99,
        };
        // 2 · (0.75 · 0.6 + 0.25 · 1.2 − 0.375) = 2 · 0.375 = 0.75.
        assert!(
            (mix.step(&t, 0.6) - 0.75).abs() < 1e-6,
            "{}",
            mix.step(&t, 0.6)
        );
        // Style 1.0: 2 · (0.75 + 0.3 − 0.375) = 1.35.
        assert!((mix.step(&t, 1.0) - 1.35).abs() < 1e-6);
        // Style 0: 2 · (0.3 − 0.375) = −0.15, or 0 when clipped.
        assert!((mix.step(&t, 0.0) + 0.15).abs() < 1e-6);
        let clipped = RewardMix {
            only_positive: true,
            ..mix
        };
        assert_eq!(clipped.step(&t, 0.0), 0.0);
        // Without AMP the style reward plays no part: 2 · (1.2 − 0.375) = 1.65.
        let plain = RewardMix { amp: false, ..mix };
        assert!((plain.step(&t, 0.0) - 1.65).abs() < 1e-6);
        assert_eq!(plain.step(&t, 0.0), plain.step(&t, 1.0));
        // A time-out adds the discounted value of the state reached; a fall adds nothing.
        assert!((mix.bootstrapped(0.6, 10.0) - (0.6 + 9.9)).abs() < 1e-5);
    }

    #[test]
    fn terms_round_trip_through_the_buffer_order() {
        let t = terms();
        let a = t.to_array();
        assert_eq!(RewardTerms::from_slice(&a), t);
        for (name, v) in drdp_sim::rewards::REWARD_TERM_NAMES.iter().zip(a) {
            if *name == "tracking_lin_vel" {
                assert_eq!(v, 0.8);
            }
            if *name == "feet_air_time" {
                assert_eq!(v, 0.25);
            }
            if *name == "gait_joint_reference" {
                assert_eq!(v, 0.25);
            }
            if *name == "joint_deviation" {
                assert_eq!(v, -0.125);
            }
        }
    }
}
