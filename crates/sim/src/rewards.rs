//! Task and regularization reward terms (SPEC §3), as pure functions of the state. Each term
//! is returned separately so trainers can log them; `env` weights and sums them.

use serde::{Deserialize, Serialize};

/// One step's reward terms, weighted, by name. The first six are SPEC §3's; `action_rate` and
/// `feet_air_time` are borrowed from legged_gym, `gait_contact` from unitree_rl_gym,
/// `gait_joint_reference` from Humanoid-Gym and `joint_deviation` from Isaac Lab's H1 task
/// (SPEC §3 allows public recipes when the expert does not learn), and weigh 0 by default. The two tracking terms are the task reward (which
/// AMP blends with the style reward); the rest regularize. `T` is f64 while the env computes
/// them, f32 in the vector env's buffers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewardTerms<T = f32> {
    pub tracking_lin_vel: T,
    pub tracking_ang_vel: T,
    pub dof_pos_limits: T,
    pub dof_vel: T,
    pub dof_acc: T,
    pub base_orientation: T,
    pub action_rate: T,
    pub feet_air_time: T,
    pub gait_contact: T,
    pub gait_joint_reference: T,
    pub joint_deviation: T,
    pub feet_swing_height: T,
}

/// The names of `RewardTerms`' fields, in the order of `to_array` and of the vector env's
/// `reward_terms` buffer (and the config's `[env.rewards]` keys).
pub const REWARD_TERM_NAMES: [&str; 12] = [
    "tracking_lin_vel",
    "tracking_ang_vel",
    "dof_pos_limits",
    "dof_vel",
    "dof_acc",
    "base_orientation",
    "action_rate",
    "feet_air_time",
    "gait_contact",
    "gait_joint_reference",
    "joint_deviation",
    "feet_swing_height",
];
pub const NUM_REWARD_TERMS: usize = REWARD_TERM_NAMES.len();

impl<T: Copy + std::iter::Sum<T> + std::ops::Add<Output = T>> RewardTerms<T> {
    /// In `REWARD_TERM_NAMES` order.
    pub fn to_array(&self) -> [T; NUM_REWARD_TERMS] {
        [
            self.tracking_lin_vel,
            self.tracking_ang_vel,
            self.dof_pos_limits,
            self.dof_vel,
            self.dof_acc,
            self.base_orientation,
            self.action_rate,
            self.feet_air_time,
            self.gait_contact,
            self.gait_joint_reference,
            self.joint_deviation,
            self.feet_swing_height,
        ]
    }

    /// From values in `REWARD_TERM_NAMES` order.
    pub fn from_slice(v: &[T]) -> RewardTerms<T> {
        assert_eq!(v.len(), NUM_REWARD_TERMS, "reward terms");
        RewardTerms {
            tracking_lin_vel: v[0],
            tracking_ang_vel: v[1],
            dof_pos_limits: v[2],
            dof_vel: v[3],
            dof_acc: v[4],
            base_orientation: v[5],
            action_rate: v[6],
            feet_air_time: v[7],
            gait_contact: v[8],
            gait_joint_reference: v[9],
            joint_deviation: v[10],
            feet_swing_height: v[11],
        }
    }

    pub fn map<U>(&self, f: impl Fn(T) -> U) -> RewardTerms<U> {
        RewardTerms {
            tracking_lin_vel: f(self.tracking_lin_vel),
            tracking_ang_vel: f(self.tracking_ang_vel),
            dof_pos_limits: f(self.dof_pos_limits),
            dof_vel: f(self.dof_vel),
            dof_acc: f(self.dof_acc),
            base_orientation: f(self.base_orientation),
            action_rate: f(self.action_rate),
            feet_air_time: f(self.feet_air_time),
            gait_contact: f(self.gait_contact),
            gait_joint_reference: f(self.gait_joint_reference),
            joint_deviation: f(self.joint_deviation),
            feet_swing_height: f(self.feet_swing_height),
        }
    }

    /// The task reward: velocity tracking, linear plus yaw.
    pub fn task(&self) -> T {
        self.tracking_lin_vel + self.tracking_ang_vel
    }

    /// The regularization terms, summed in order.
    pub fn regularization(&self) -> T {
        self.to_array()[2..].iter().copied().sum()
    }

    /// Every term, summed in order (the env's reward without style).
    pub fn total(&self) -> T {
        self.to_array().iter().copied().sum()
    }
}

/// How a tracking term turns a velocity error e into a reward in (0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackingKernel {
    /// exp(−e): paper eq. 1. Its slope is steepest at e = 0, so small errors cost the most per
    /// m/s: a stepping-in-place wobble of 0.15 m/s loses 14 % of the linear term.
    #[default]
    Exponential,
    /// exp(−e²/σ) with σ = `rewards.tracking_sigma`: legged_gym's kernel (σ 0.25). Flat near
    /// e = 0 (the same wobble loses 9 % at σ 0.25) and steeper at errors of a command's size,
    /// so standing still under a turn or sideways command pays less than with `exponential`.
    Gaussian,
}

impl TrackingKernel {
    /// The kernel at error `e` ≥ 0.
    pub fn eval(self, e: f64, sigma: f64) -> f64 {
        match self {
            TrackingKernel::Exponential => (-e).exp(),
            TrackingKernel::Gaussian => (-e * e / sigma).exp(),
        }
    }
}

/// kernel(‖v̂_xy − v_xy‖): paper eq. 1, linear part (unweighted).
pub fn lin_vel_tracking(
    kernel: TrackingKernel,
    sigma: f64,
    cmd_xy: [f64; 2],
    vel_xy: [f64; 2],
) -> f64 {
    let (dx, dy) = (cmd_xy[0] - vel_xy[0], cmd_xy[1] - vel_xy[1]);
    kernel.eval((dx * dx + dy * dy).sqrt(), sigma)
}

/// kernel(|ω̂ − ω|): paper eq. 1, yaw part (unweighted).
pub fn ang_vel_tracking(kernel: TrackingKernel, sigma: f64, cmd_yaw: f64, yaw_rate: f64) -> f64 {
    kernel.eval((cmd_yaw - yaw_rate).abs(), sigma)
}

/// Σ_j w_j |q_j − q_default_j| (Isaac Lab's `joint_deviation_l1`, weighted per joint; a
/// penalty when the weights are ≤ 0).
pub fn joint_deviation(q: &[f64], q_default: &[f64], weights: &[f64]) -> f64 {
    q.iter()
        .zip(q_default)
        .zip(weights)
        .map(|((q, q0), w)| w * (q - q0).abs())
        .sum()
}

/// Σ distance beyond the soft joint limits (rad); soft limits shrink each range about its
/// middle by `soft`.
pub fn dof_pos_limit_violation(q: &[f64], ranges: &[[f64; 2]], soft: f64) -> f64 {
    q.iter()
        .zip(ranges)
        .map(|(&q, r)| {
            let mid = 0.5 * (r[0] + r[1]);
            let half = 0.5 * (r[1] - r[0]) * soft;
            let (lo, hi) = (mid - half, mid + half);
            (lo - q).max(0.0) + (q - hi).max(0.0)
        })
        .sum()
}

pub fn squared_norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// legged_gym's feet-air-time term: at each foot's first ground contact after a swing,
/// (air time − target); nothing while the command asks to stand (‖v̂_xy‖ ≤ 0.1). Rewards
/// steps of at least `target_s` and stops shuffling. With `when_turning`, a turn in place
/// (|ω̂| > 0.1) pays too: legged_gym's rule leaves a policy told to turn on the spot nothing
/// for stepping, and standing still is then its cheapest answer.
pub fn feet_air_time(
    first_contact: [bool; 2],
    air_time_s: [f64; 2],
    target_s: f64,
    command: [f64; 3],
    when_turning: bool,
) -> f64 {
    if !air_time_pays(command, when_turning) {
        return 0.0;
    }
    (0..2)
        .filter(|&f| first_contact[f])
        .map(|f| air_time_s[f] - target_s)
        .sum()
}

/// Both air-time rules' gate: a walking command (‖v̂_xy‖ > 0.1), or with `when_turning` a
/// turn in place (|ω̂| > 0.1).
fn air_time_pays(command: [f64; 3], when_turning: bool) -> bool {
    command[0].hypot(command[1]) > 0.1 || (when_turning && command[2].abs() > 0.1)
}

/// unitree_rl_gym's `feet_swing_height` term (H1, G1: −20 with a 0.08 m target): per foot in
/// the air, (rise − target)², rise being the foot's height above the terrain under it less its
/// height there when it last stood — a clearance target, so that a swing neither scuffs nor
/// lifts the knee high (run G2 stepped 20 cm high); nothing while the command asks to stand.
pub fn feet_swing_height(
    contact: [bool; 2],
    rise_m: [f64; 2],
    target_m: f64,
    command: [f64; 3],
) -> f64 {
    if !air_time_pays(command, true) {
        return 0.0;
    }
    (0..2)
        .filter(|&f| !contact[f])
        .map(|f| (rise_m[f] - target_m).powi(2))
        .sum()
}

/// unitree_rl_gym's `contact` term (H1, G1): per foot, 1 when its contact agrees with its
/// gait-clock phase (stance while the leg's phase < `stance_fraction`), summed over both feet
/// (0–2); nothing while the command asks to stand (the air-time gate with turning), so a
/// standing command may stand still.
pub fn gait_contact(
    contact: [bool; 2],
    leg_phases: [f64; 2],
    stance_fraction: f64,
    command: [f64; 3],
) -> f64 {
    if !air_time_pays(command, true) {
        return 0.0;
    }
    (0..2)
        .filter(|&f| contact[f] == (leg_phases[f] < stance_fraction))
        .count() as f64
}

/// The leg joints a gait-clock joint reference bends, per leg, as indices into the 19 joints
/// (hip pitch, knee, ankle), and the direction each bends to lift the foot: the hip flexes
/// forward (−), the knee bends (+), the ankle flexes back (−) — twice as far at the knee, so
/// the foot rises level, as Humanoid-Gym's reference does.
pub const GAIT_REFERENCE_JOINTS: [[(usize, f64); 3]; 2] = [
    [(2, -1.0), (3, 2.0), (4, -1.0)],
    [(7, -1.0), (8, 2.0), (9, -1.0)],
];

/// Humanoid-Gym's `joint_pos` term on the gait clock: exp(−2 ‖q − q_ref‖) over both legs'
/// hip-pitch, knee and ankle joints, where q_ref is the default pose with each leg, during its
/// swing (phase ≥ `stance_fraction`), bent by `amplitude` · sin(π · swing progress) along
/// `GAIT_REFERENCE_JOINTS`. A dense target where `gait_contact` is all-or-nothing: every bit
/// of knee bend at the right phase pays. Nothing while the command asks to stand.
pub fn gait_joint_reference(
    q: &[f64],
    default_q: &[f64],
    leg_phases: [f64; 2],
    stance_fraction: f64,
    amplitude: f64,
    command: [f64; 3],
) -> f64 {
    if !air_time_pays(command, true) {
        return 0.0;
    }
    let mut sq = 0.0;
    for (leg, joints) in GAIT_REFERENCE_JOINTS.iter().enumerate() {
        let p = leg_phases[leg];
        let lift = if p >= stance_fraction {
            (std::f64::consts::PI * (p - stance_fraction) / (1.0 - stance_fraction)).sin()
        } else {
            0.0
        };
        for &(j, dir) in joints {
            let d = q[j] - (default_q[j] + dir * amplitude * lift);
            sq += d * d;
        }
    }
    (-2.0 * sq.sqrt()).exp()
}

/// Which rule turns the feet's swing and stance times into the air-time term.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeetAirTimeRule {
    /// legged_gym: (air time − target) at each touch-down. A step shorter than the target
    /// costs, so the first shuffling steps of a policy that stands are punished.
    #[default]
    LeggedGym,
    /// Isaac Lab's `feet_air_time_positive_biped` (its H1 velocity task): every control step
    /// in single stance pays min(stance foot's contact time, swing foot's air time), capped at
    /// the target; double stance and flight pay nothing. Never negative, so lifting one foot
    /// pays at once.
    PositiveBiped,
}

/// Isaac Lab's positive biped air-time term: in single stance, the time both feet have been
/// in their current mode (the smaller), capped at `target_s`; 0 otherwise and while the
/// command asks to stand (the same gate as `feet_air_time`).
pub fn feet_air_time_positive_biped(
    contact: [bool; 2],
    air_time_s: [f64; 2],
    contact_time_s: [f64; 2],
    target_s: f64,
    command: [f64; 3],
    when_turning: bool,
) -> f64 {
    if !air_time_pays(command, when_turning) || contact[0] == contact[1] {
        return 0.0;
    }
    let in_mode = |f: usize| {
        if contact[f] {
            contact_time_s[f]
        } else {
            air_time_s[f]
        }
    };
    in_mode(0).min(in_mode(1)).min(target_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_deviation_weighs_each_joint_s_distance_from_the_default_pose() {
        let cfg = crate::config::RewardConfig {
            joint_deviation_hip: -0.2,
            joint_deviation_arms: -0.1,
            joint_deviation_torso: -0.5,
            ..Default::default()
        };
        let w = cfg.joint_deviation_weights();
        let q0 = crate::config::ControlConfig::default().default_joint_pos_rad;
        assert_eq!(joint_deviation(&q0, &q0, &w), 0.0);
        // Left shoulder yaw (13) 0.16 rad off, right hip roll (6) −0.1, torso (10) 0.2, and a
        // knee (3) bent 0.5 further, which no key weighs.
        let mut q = q0;
        q[13] -= 0.16;
        q[6] -= 0.1;
        q[10] += 0.2;
        q[3] += 0.5;
        let want = -0.1 * 0.16 - 0.2 * 0.1 - 0.5 * 0.2;
        assert!((joint_deviation(&q, &q0, &w) - want).abs() < 1e-12);
        for (j, name) in crate::JOINT_NAMES.iter().enumerate() {
            let expect = match *name {
                n if n.contains("hip_yaw") || n.contains("hip_roll") => -0.2,
                n if n.contains("shoulder") || n.contains("elbow") => -0.1,
                "torso" => -0.5,
                _ => 0.0,
            };
            assert_eq!(w[j], expect, "{name}");
        }
    }

    #[test]
    fn positive_biped_air_time_pays_single_stance_only_capped() {
        let walk = [0.5, 0.0, 0.0];
        let turn = [0.0, 0.0, 0.5];
        // (contact, air time, contact time, command, when_turning) → payment.
        let cases = [
            // Left in stance 0.3 s, right swinging 0.1 s: the smaller, 0.1.
            ([true, false], [0.0, 0.1], [0.3, 0.0], walk, false, 0.1),
            // Both long: capped at the target.
            ([false, true], [0.7, 0.0], [0.0, 0.9], walk, false, 0.4),
            // Double stance and flight pay nothing.
            ([true, true], [0.0, 0.0], [0.3, 0.3], walk, false, 0.0),
            ([false, false], [0.2, 0.2], [0.0, 0.0], walk, false, 0.0),
            // A stand command pays nothing; a turn in place only with `when_turning`.
            ([true, false], [0.0, 0.2], [0.3, 0.0], [0.0; 3], true, 0.0),
            ([true, false], [0.0, 0.2], [0.3, 0.0], turn, false, 0.0),
            ([true, false], [0.0, 0.2], [0.3, 0.0], turn, true, 0.2),
        ];
        for (contact, air, stance, command, when_turning, want) in cases {
            let got =
                feet_air_time_positive_biped(contact, air, stance, 0.4, command, when_turning);
            assert_eq!(got, want, "{contact:?} {air:?} {stance:?} {command:?}");
        }
    }

    #[test]
    fn swing_height_charges_the_feet_in_the_air_for_missing_the_target() {
        let walk = [0.8, 0.0, 0.0];
        // Left stands (not charged), right swings 0.2 m high against 0.08.
        let got = feet_swing_height([true, false], [0.3, 0.2], 0.08, walk);
        assert!((got - 0.12f64.powi(2)).abs() < 1e-12, "{got}");
        assert_eq!(
            feet_swing_height([false, false], [0.08, 0.08], 0.08, walk),
            0.0
        );
        assert!(feet_swing_height([false, true], [0.0, 0.0], 0.08, walk) > 0.0);
        assert_eq!(
            feet_swing_height([false, false], [0.3, 0.3], 0.08, [0.0; 3]),
            0.0
        );
    }

    #[test]
    fn gait_contact_pays_each_foot_that_follows_its_phase_unless_standing() {
        let walk = [0.5, 0.0, 0.0];
        // Left in its stance half, right in its swing half.
        let phases = [0.2, 0.7];
        assert_eq!(gait_contact([true, false], phases, 0.55, walk), 2.0);
        assert_eq!(gait_contact([true, true], phases, 0.55, walk), 1.0);
        assert_eq!(gait_contact([false, true], phases, 0.55, walk), 0.0);
        // The stance fraction sets the boundary: at 0.75 the right foot (0.7) is in stance.
        assert_eq!(gait_contact([true, true], phases, 0.75, walk), 2.0);
        // A turn in place pays; a standing command does not.
        assert_eq!(
            gait_contact([true, false], phases, 0.55, [0.0, 0.0, 0.5]),
            2.0
        );
        assert_eq!(gait_contact([true, false], phases, 0.55, [0.0; 3]), 0.0);
    }

    #[test]
    fn the_joint_reference_bends_the_swing_leg_by_its_phase() {
        let default_q = [0.1; 19];
        let walk = [0.5, 0.0, 0.0];
        // Left in stance, right mid-swing (phase 0.775 with stance 0.55: progress 0.5, lift 1).
        let phases = [0.2, 0.775];
        let mut q = default_q;
        q[7] -= 0.25;
        q[8] += 0.5;
        q[9] -= 0.25;
        let r = |q: &[f64], c| gait_joint_reference(q, &default_q, phases, 0.55, 0.25, c);
        assert!((r(&q, walk) - 1.0).abs() < 1e-12, "{}", r(&q, walk));
        // Standing straight misses the swing by ‖(0.25, 0.5, 0.25)‖.
        let want = (-2.0 * (0.25f64 * 0.25 * 2.0 + 0.25).sqrt()).exp();
        assert!((r(&default_q, walk) - want).abs() < 1e-12);
        // Joints outside the reference do not count; a standing command pays nothing.
        q[0] = 3.0;
        assert!((r(&q, walk) - 1.0).abs() < 1e-12);
        assert_eq!(r(&q, [0.0; 3]), 0.0);
    }

    #[test]
    fn tracking_is_one_when_exact_and_decays() {
        let k = TrackingKernel::Exponential;
        assert_eq!(lin_vel_tracking(k, 0.25, [0.5, 0.1], [0.5, 0.1]), 1.0);
        let e1 = lin_vel_tracking(k, 0.25, [1.0, 0.0], [0.0, 0.0]);
        assert!((e1 - (-1.0f64).exp()).abs() < 1e-12);
        let e2 = lin_vel_tracking(k, 0.25, [0.3, 0.4], [0.0, 0.0]);
        assert!((e2 - (-0.5f64).exp()).abs() < 1e-12);
        assert!((ang_vel_tracking(k, 0.25, 1.0, -1.0) - (-2.0f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn gaussian_kernel_is_flat_near_zero_and_divides_by_sigma() {
        let g = TrackingKernel::Gaussian;
        assert_eq!(ang_vel_tracking(g, 0.25, 0.5, 0.5), 1.0);
        // ‖(0.3, 0.4)‖ = 0.5: exp(−0.25 / 0.25) = e⁻¹.
        let v = lin_vel_tracking(g, 0.25, [0.3, 0.4], [0.0, 0.0]);
        assert!((v - (-1.0f64).exp()).abs() < 1e-12, "{v}");
        assert!((ang_vel_tracking(g, 0.5, 1.0, 0.0) - (-2.0f64).exp()).abs() < 1e-12);
        // The point of the option: a 0.15 m/s wobble costs less than under exp(−e), and
        // standing still under a 0.5 rad/s turn pays less.
        let e = TrackingKernel::Exponential;
        assert!(g.eval(0.15, 0.25) > e.eval(0.15, 0.25));
        assert!(g.eval(0.5, 0.25) < e.eval(0.5, 0.25));
    }

    #[test]
    fn air_time_pays_only_at_touchdown_while_walking() {
        let walk = [1.0, 0.0, 0.0];
        assert_eq!(
            feet_air_time([false, false], [0.6, 0.6], 0.4, walk, false),
            0.0
        );
        assert!((feet_air_time([true, false], [0.6, 0.9], 0.4, walk, false) - 0.2).abs() < 1e-12);
        let side = [0.0, 0.5, 0.0];
        assert!((feet_air_time([true, true], [0.1, 0.5], 0.4, side, false) + 0.2).abs() < 1e-12);
        let stand = [0.05, 0.0, 0.0];
        assert_eq!(
            feet_air_time([true, true], [0.9, 0.9], 0.4, stand, true),
            0.0
        );
        // A turn in place pays only with `when_turning`.
        let turn = [0.0, 0.0, 0.5];
        assert_eq!(
            feet_air_time([true, false], [0.9, 0.1], 0.4, turn, false),
            0.0
        );
        assert!((feet_air_time([true, false], [0.9, 0.1], 0.4, turn, true) - 0.5).abs() < 1e-12);
        let slow_turn = [0.0, 0.0, 0.05];
        assert_eq!(
            feet_air_time([true, false], [0.9, 0.1], 0.4, slow_turn, true),
            0.0
        );
    }

    #[test]
    fn limit_violation_counts_only_beyond_soft_limits() {
        let ranges = [[-1.0, 1.0], [0.0, 2.0]];
        assert_eq!(dof_pos_limit_violation(&[0.0, 1.0], &ranges, 0.9), 0.0);
        // Soft range of [−1, 1] at 0.9 is [−0.9, 0.9]: 0.95 is 0.05 beyond.
        let v = dof_pos_limit_violation(&[0.95, -0.1], &ranges, 0.9);
        // [0, 2] at 0.9 is [0.1, 1.9]: −0.1 is 0.2 beyond.
        assert!((v - 0.25).abs() < 1e-12, "{v}");
    }
}
