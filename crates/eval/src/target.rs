//! The two evaluation targets of the study (SPEC §5, paper §5): flat without randomization,
//! and randomized (terrain + the milder evaluation dynamics ranges).
use drdp_sim::{SimConfig, SimError};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Target {
    Flat,
    Randomized,
}

impl Target {
    /// Both targets, in the order tables list them.
    pub const ALL: [Target; 2] = [Target::Flat, Target::Randomized];

    pub fn parse(s: &str) -> Result<Target, SimError> {
        match s {
            "flat" => Ok(Target::Flat),
            "randomized" | "rough" => Ok(Target::Randomized),
            other => Err(SimError::Config {
                key: "target".into(),
                message: format!("unknown target `{other}`; choose flat or randomized"),
            }),
        }
    }
    pub const fn name(self) -> &'static str {
        match self {
            Target::Flat => "flat",
            Target::Randomized => "randomized",
        }
    }
    /// The control period (s) of the target's env preset.
    pub fn policy_dt_s(self) -> f64 {
        self.config()
            .expect("the embedded eval presets parse (tested)")
            .control
            .policy_dt_s()
    }
    /// The env preset of the target (`configs/env/eval-*.toml`).
    pub fn config(self) -> Result<SimConfig, SimError> {
        SimConfig::preset(match self {
            Target::Flat => "eval-flat",
            Target::Randomized => "eval-randomized",
        })
    }
}
