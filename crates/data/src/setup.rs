//! The study's 8 collection setups (SPEC §5): one randomization family at a time, the
//! terrain+perturbations pair, all of them, or none — on the training preset's ranges.
use drdp_sim::config::Family;
use drdp_sim::SimConfig;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Setup {
    None,
    Dynamics,
    Perturbations,
    Terrain,
    Scales,
    InitState,
    #[serde(rename = "terrain+perturbations")]
    TerrainPerturbations,
    All,
}

impl Setup {
    pub const ALL: [Setup; 8] = [
        Setup::None,
        Setup::Dynamics,
        Setup::Perturbations,
        Setup::Terrain,
        Setup::Scales,
        Setup::InitState,
        Setup::TerrainPerturbations,
        Setup::All,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Setup::None => "none",
            Setup::Dynamics => "dynamics",
            Setup::Perturbations => "perturbations",
            Setup::Terrain => "terrain",
            Setup::Scales => "scales",
            Setup::InitState => "init-state",
            Setup::TerrainPerturbations => "terrain+perturbations",
            Setup::All => "all",
        }
    }

    pub fn parse(s: &str) -> Result<Setup, crate::DataError> {
        Setup::ALL
            .into_iter()
            .find(|x| x.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Setup::ALL.iter().map(|x| x.name()).collect();
                crate::DataError::Invalid(format!(
                    "unknown setup `{s}`; choose one of {}",
                    names.join(", ")
                ))
            })
    }

    pub fn families(self) -> Vec<Family> {
        match self {
            Setup::None => vec![],
            Setup::Dynamics => vec![Family::Dynamics],
            Setup::Perturbations => vec![Family::Perturbations],
            Setup::Terrain => vec![Family::Terrain],
            Setup::Scales => vec![Family::Scale],
            Setup::InitState => vec![Family::InitState],
            Setup::TerrainPerturbations => vec![Family::Terrain, Family::Perturbations],
            Setup::All => Family::ALL.to_vec(),
        }
    }

    /// The env config of this setup: `base` (the training preset) with only its families on.
    pub fn env_config(self, base: &SimConfig) -> SimConfig {
        let mut cfg = base.clone();
        cfg.randomization.only(&self.families());
        cfg
    }
}
