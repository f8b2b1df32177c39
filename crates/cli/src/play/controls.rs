//! What each key of `drdp play` does to the velocity command and the session, apart from any
//! window: the mapping is plain data, so it is tested without a display.
use drdp_sim::config::CommandConfig;

/// The keys `drdp play` acts on (physical positions: W/A/S/D sit where they do on a QWERTY
/// keyboard whatever the layout).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Faster,
    Slower,
    Left,
    Right,
    TurnLeft,
    TurnRight,
    Stop,
    Push,
    Reset,
    SwitchPolicy,
    Help,
    Screenshot,
    Quit,
}

/// Key names as `xdotool` and people write them, and what they do; the help overlay lists
/// this table.
pub const KEYS: &[(&str, Action, &str)] = &[
    ("W / S", Action::Faster, "forward speed + / −"),
    ("A / D", Action::Left, "sideways speed left / right"),
    ("Q / E", Action::TurnLeft, "yaw rate left / right"),
    ("space", Action::Stop, "zero command"),
    ("P", Action::Push, "push (random direction)"),
    ("R", Action::Reset, "reset (new episode)"),
    ("Tab", Action::SwitchPolicy, "next loaded policy"),
    ("F1", Action::Help, "this help"),
    ("F12", Action::Screenshot, "screenshot (PNG)"),
    ("Esc", Action::Quit, "quit"),
];

/// One press of W or S changes vx by this much (m/s); A/D change vy likewise.
pub const SPEED_STEP_MPS: f64 = 0.1;
/// One press of Q or E changes the yaw rate by this much (rad/s).
pub const YAW_STEP_RADPS: f64 = 0.2;

/// The velocity command a person steers, kept inside the range the policy was trained on.
#[derive(Debug, Clone, PartialEq)]
pub struct Steering {
    pub command: [f64; 3],
    limits: [[f64; 2]; 3],
}

impl Steering {
    /// Starts at zero (standing), limited to the given command ranges widened to include zero.
    pub fn new(c: &CommandConfig) -> Steering {
        let lim = |r: &drdp_sim::config::Range| [r.min.min(0.0), r.max.max(0.0)];
        Steering {
            command: [0.0; 3],
            limits: [
                lim(&c.lin_vel_x_mps),
                lim(&c.lin_vel_y_mps),
                lim(&c.ang_vel_yaw_radps),
            ],
        }
    }

    /// Applies a command key; returns whether it was one.
    pub fn apply(&mut self, action: Action) -> bool {
        let (axis, delta) = match action {
            Action::Faster => (0, SPEED_STEP_MPS),
            Action::Slower => (0, -SPEED_STEP_MPS),
            Action::Left => (1, SPEED_STEP_MPS),
            Action::Right => (1, -SPEED_STEP_MPS),
            Action::TurnLeft => (2, YAW_STEP_RADPS),
            Action::TurnRight => (2, -YAW_STEP_RADPS),
            Action::Stop => {
                self.command = [0.0; 3];
                return true;
            }
            _ => return false,
        };
        let [lo, hi] = self.limits[axis];
        // Round to the step so that repeated presses land on 0.1, 0.2, … exactly as shown.
        let v = ((self.command[axis] + delta) * 100.0).round() / 100.0;
        self.command[axis] = v.clamp(lo, hi);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drdp_sim::config::Range;

    fn steering() -> Steering {
        let c = CommandConfig {
            lin_vel_x_mps: Range::new(-1.0, 1.0),
            lin_vel_y_mps: Range::new(-0.7, 0.7),
            ang_vel_yaw_radps: Range::new(-1.57, 1.57),
            ..CommandConfig::default()
        };
        Steering::new(&c)
    }

    #[test]
    fn keys_step_the_command_and_stop_at_the_trained_range() {
        let mut s = steering();
        assert_eq!(s.command, [0.0; 3]);
        for _ in 0..3 {
            s.apply(Action::Faster);
        }
        s.apply(Action::Right);
        s.apply(Action::TurnLeft);
        assert_eq!(s.command, [0.3, -0.1, 0.2]);
        for _ in 0..30 {
            s.apply(Action::Faster);
            s.apply(Action::TurnRight);
        }
        assert_eq!(s.command, [1.0, -0.1, -1.57]);
        for _ in 0..25 {
            s.apply(Action::Slower);
        }
        assert_eq!(s.command[0], -1.0);
        assert!(s.apply(Action::Stop));
        assert_eq!(s.command, [0.0; 3]);
        assert!(!s.apply(Action::Push), "a push is not a command key");
    }

    #[test]
    fn a_range_without_zero_is_widened_to_allow_standing() {
        let c = CommandConfig {
            lin_vel_x_mps: Range::new(0.5, 1.0),
            ..CommandConfig::default()
        };
        let s = Steering::new(&c);
        assert_eq!(s.limits[0], [0.0, 1.0]);
    }
}
