//! Loading datasets for training: only the asked-for columns, as flat f32 arrays, with
//! episode boundaries; several datasets concatenate. The window sampler cuts (observation
//! history, action horizon) windows as diffusion_policy does, repeating the first frame of an
//! episode before its start and the last frame after its end.
use crate::collect::read_manifest;
use crate::files::{f32_col, f32_list, read_parquet};
use crate::schema::{data_path, VECTOR_FEATURES};
use crate::{file_err, Result};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct Dataset {
    /// Column name → (width, values `[frame][width]`).
    pub columns: BTreeMap<String, (usize, Vec<f32>)>,
    /// Exclusive end frame of each episode, over all loaded datasets.
    pub episode_ends: Vec<usize>,
    pub sources: Vec<PathBuf>,
    /// The control block (gains, action scale, default pose) the data was collected under,
    /// the same for every loaded dataset (`load` refuses a mix); `None` for data built in
    /// memory without one.
    pub control: Option<drdp_sim::config::ControlConfig>,
}

impl Dataset {
    pub fn frames(&self) -> usize {
        self.episode_ends.last().copied().unwrap_or(0)
    }
    pub fn column(&self, name: &str) -> &[f32] {
        &self.columns[name].1
    }
    pub fn width(&self, name: &str) -> usize {
        self.columns[name].0
    }
    /// (start, end) of each episode.
    pub fn episodes(&self) -> Vec<(usize, usize)> {
        let mut s = 0;
        self.episode_ends
            .iter()
            .map(|&e| {
                let r = (s, e);
                s = e;
                r
            })
            .collect()
    }
}

fn width_of(name: &str) -> Option<usize> {
    if name == "next.reward" {
        return Some(1);
    }
    VECTOR_FEATURES.iter().find(|f| f.0 == name).map(|f| f.1)
}

/// Loads `columns` of every dataset in `dirs`, in order.
pub fn load(dirs: &[PathBuf], columns: &[&str]) -> Result<Dataset> {
    let mut cols: BTreeMap<String, (usize, Vec<f32>)> = BTreeMap::new();
    for c in columns {
        let w = width_of(c).ok_or_else(|| crate::DataError::Invalid(format!("unknown column `{c}`; float columns are observation.state, observation.privileged, action, observation.command, next.reward")))?;
        cols.insert(c.to_string(), (w, Vec::new()));
    }
    let mut ends = Vec::new();
    let mut offset = 0usize;
    let mut control: Option<(drdp_sim::config::ControlConfig, &PathBuf)> = None;
    for dir in dirs {
        let m = read_manifest(dir)?
            .ok_or_else(|| file_err(&dir.join("manifest.json"), "missing: not a drdp dataset"))?;
        match &control {
            Some((c, first)) if *c != m.env.control => {
                return Err(file_err(
                    &dir.join("manifest.json"),
                    format!(
                        "collected under another control block (gains, action scale or default pose) than {}: one policy learns from data of one robot; train on them separately",
                        first.display()
                    ),
                ))
            }
            Some(_) => {}
            None => control = Some((m.env.control.clone(), dir)),
        }
        if !m.complete {
            return Err(file_err(
                &dir.join("manifest.json"),
                "the collection is incomplete; finish it with the same `drdp collect` command",
            ));
        }
        for s in &m.shards {
            let path = dir.join(data_path(s.chunk_index, s.file_index));
            let b = read_parquet(&path, Some(columns))?;
            for (name, (_, v)) in cols.iter_mut() {
                let data = if name == "next.reward" {
                    f32_col(&b, name, &path)?
                } else {
                    f32_list(&b, name, &path)?
                };
                v.extend_from_slice(&data);
            }
            for &l in &s.episode_lengths {
                offset += l as usize;
                ends.push(offset);
            }
        }
    }
    Ok(Dataset {
        columns: cols,
        episode_ends: ends,
        sources: dirs.to_vec(),
        control: control.map(|(c, _)| c),
    })
}

/// Windows of `n_obs` observation frames ending at t and `horizon` action frames from t.
pub struct WindowSampler {
    pub n_obs: usize,
    pub horizon: usize,
    /// (t, episode start, episode end) for every frame t of every episode.
    pub anchors: Vec<(usize, usize, usize)>,
}

impl WindowSampler {
    pub fn new(data: &Dataset, n_obs: usize, horizon: usize) -> WindowSampler {
        let anchors = data
            .episodes()
            .into_iter()
            .flat_map(|(s, e)| (s..e).map(move |t| (t, s, e)))
            .collect();
        WindowSampler {
            n_obs,
            horizon,
            anchors,
        }
    }

    pub fn len(&self) -> usize {
        self.anchors.len()
    }

    pub fn is_empty(&self) -> bool {
        self.anchors.is_empty()
    }

    /// Frame indices of window `i`: observations (oldest first) and actions.
    pub fn window(&self, i: usize) -> (Vec<usize>, Vec<usize>) {
        let (t, s, e) = self.anchors[i];
        let obs = (0..self.n_obs)
            .map(|k| (t + k + 1).saturating_sub(self.n_obs).max(s))
            .collect();
        let act = (0..self.horizon).map(|k| (t + k).min(e - 1)).collect();
        (obs, act)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_pad_with_edge_frames() {
        let data = Dataset {
            columns: BTreeMap::new(),
            episode_ends: vec![3, 8],
            sources: vec![],
            control: None,
        };
        let w = WindowSampler::new(&data, 2, 4);
        assert_eq!(w.len(), 8);
        // First frame of episode 0: history repeats frame 0; actions run past the end.
        assert_eq!(w.window(0), (vec![0, 0], vec![0, 1, 2, 2]));
        assert_eq!(w.window(2), (vec![1, 2], vec![2, 2, 2, 2]));
        // Episode 1 starts at frame 3: no frame of episode 0 leaks in.
        assert_eq!(w.window(3), (vec![3, 3], vec![3, 4, 5, 6]));
        assert_eq!(w.window(7), (vec![6, 7], vec![7, 7, 7, 7]));
    }
}
