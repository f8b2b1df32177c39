//! Procedural height-field terrain: a square grid of tiles, each one of the IsaacGym
//! `terrain_utils` kinds (flat, random bumps, pyramid slopes, stairs up/down, discrete
//! obstacles, waves) at a sampled difficulty. Tile borders sit at height 0 so tiles join
//! without cliffs, and each tile centre keeps a flat platform to spawn on.
//!
//! This module owns the heights and their queries; `env` copies them into the MuJoCo
//! height field. Queries interpolate on MuJoCo's own triangulation, so the height under a
//! foot is the height the contact solver sees.
use crate::config::TerrainConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerrainKind {
    Flat,
    Bumps,
    Slopes,
    StairsUp,
    StairsDown,
    Obstacles,
    Waves,
}

impl TerrainKind {
    /// Order matches `TerrainMix::weights`.
    pub const ALL: [TerrainKind; 7] = [
        TerrainKind::Flat,
        TerrainKind::Bumps,
        TerrainKind::Slopes,
        TerrainKind::StairsUp,
        TerrainKind::StairsDown,
        TerrainKind::Obstacles,
        TerrainKind::Waves,
    ];
}

/// One tile's sampled kind and difficulty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TileParams {
    pub kind: TerrainKind,
    pub difficulty: f64,
}

/// Everything needed to regenerate an episode's terrain exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TerrainParams {
    /// Seed of the per-tile noise (bumps, obstacles).
    pub seed: u64,
    /// Row-major over tiles (row = y).
    pub tiles: Vec<TileParams>,
}

impl TerrainParams {
    pub fn sample(cfg: &TerrainConfig, rng: &mut impl Rng) -> TerrainParams {
        let n = (cfg.tiles_per_side * cfg.tiles_per_side) as usize;
        let w = cfg.mix.weights();
        let total: f64 = w.iter().sum();
        let tiles = (0..n)
            .map(|_| {
                let mut u = rng.random::<f64>() * total;
                let mut kind = TerrainKind::Flat;
                for (k, wk) in TerrainKind::ALL.iter().zip(w) {
                    if wk > 0.0 {
                        kind = *k;
                        if u < wk {
                            break;
                        }
                        u -= wk;
                    }
                }
                let difficulty = cfg.difficulty.min
                    + rng.random::<f64>() * (cfg.difficulty.max - cfg.difficulty.min);
                TileParams { kind, difficulty }
            })
            .collect();
        TerrainParams {
            seed: rng.random(),
            tiles,
        }
    }
}

/// Heights on a square grid centred at the origin; `heights[row * n + col]`, row along y.
#[derive(Debug, Clone)]
pub struct Heightmap {
    pub n: usize,
    pub resolution_m: f64,
    pub half_extent_m: f64,
    pub max_height_m: f64,
    pub heights: Vec<f32>,
}

impl Heightmap {
    pub fn flat(cfg: &TerrainConfig) -> Heightmap {
        let n = cfg.grid_points();
        Heightmap {
            n,
            resolution_m: cfg.resolution_m,
            half_extent_m: cfg.half_extent_m(),
            max_height_m: cfg.max_height_m,
            heights: vec![0.0; n * n],
        }
    }

    /// Regenerates all heights in place (no allocation after the first call).
    pub fn generate(&mut self, cfg: &TerrainConfig, params: &TerrainParams) {
        let t = cfg.tiles_per_side as usize;
        let tile_pts = ((cfg.tile_size_m / cfg.resolution_m).round() as usize).max(1);
        self.heights.iter_mut().for_each(|h| *h = 0.0);
        for (idx, tile) in params.tiles.iter().enumerate() {
            let (tr, tc) = (idx / t, idx % t);
            let mut rng = ChaCha8Rng::seed_from_u64(
                params.seed ^ (idx as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let gen = TileGen::new(cfg, tile, &mut rng);
            for r in 0..=tile_pts {
                for c in 0..=tile_pts {
                    let (row, col) = (tr * tile_pts + r, tc * tile_pts + c);
                    if row >= self.n || col >= self.n {
                        continue;
                    }
                    // Local coordinates from the tile centre (m).
                    let x = (c as f64 - tile_pts as f64 / 2.0) * cfg.resolution_m;
                    let y = (r as f64 - tile_pts as f64 / 2.0) * cfg.resolution_m;
                    let h = gen
                        .height(x, y, cfg)
                        .clamp(-cfg.max_height_m, cfg.max_height_m);
                    self.heights[row * self.n + col] = h as f32;
                }
            }
        }
    }

    /// Writes MuJoCo's normalised data: 0 ↔ −max_height, 1 ↔ +max_height.
    pub fn write_hfield(&self, dst: &mut [f32]) {
        let inv = 1.0 / (2.0 * self.max_height_m) as f32;
        let off = self.max_height_m as f32;
        for (d, h) in dst.iter_mut().zip(&self.heights) {
            *d = (h + off) * inv;
        }
    }

    fn at(&self, row: usize, col: usize) -> f64 {
        self.heights[row * self.n + col] as f64
    }

    /// Terrain height (m) at world (x, y), interpolated on MuJoCo's triangles; outside the
    /// field, the nearest edge height.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let last = (self.n - 1) as f64;
        let fx = ((x + self.half_extent_m) / self.resolution_m).clamp(0.0, last);
        let fy = ((y + self.half_extent_m) / self.resolution_m).clamp(0.0, last);
        let c = (fx.floor() as usize).min(self.n - 2);
        let r = (fy.floor() as usize).min(self.n - 2);
        let (u, v) = (fx - c as f64, fy - r as f64);
        let h00 = self.at(r, c);
        let h01 = self.at(r, c + 1);
        let h10 = self.at(r + 1, c);
        let h11 = self.at(r + 1, c + 1);
        // Each cell is split along the (r, c)–(r+1, c+1) diagonal.
        if u >= v {
            h00 + u * (h01 - h00) + v * (h11 - h01)
        } else {
            h00 + v * (h10 - h00) + u * (h11 - h10)
        }
    }

    pub fn min_max(&self) -> (f64, f64) {
        self.heights
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &h| {
                (lo.min(h as f64), hi.max(h as f64))
            })
    }
}

/// Shape parameters of one tile, drawn once, then evaluated per grid point.
struct TileGen {
    kind: TerrainKind,
    /// Amplitude or step/slope magnitude, per kind.
    magnitude: f64,
    /// Step width (stairs) or wavelength (waves), m.
    length: f64,
    /// Obstacle rectangles: (x0, y0, x1, y1, height).
    boxes: Vec<[f64; 5]>,
    /// Bump lattice: coarse random heights, bilinearly upsampled.
    bumps: Vec<f64>,
    bump_pts: usize,
    bump_spacing: f64,
    half: f64,
    platform_half: f64,
}

impl TileGen {
    fn new(cfg: &TerrainConfig, tile: &TileParams, rng: &mut ChaCha8Rng) -> TileGen {
        let d = tile.difficulty;
        let half = cfg.tile_size_m / 2.0;
        let mut g = TileGen {
            kind: tile.kind,
            magnitude: 0.0,
            length: 1.0,
            boxes: Vec::new(),
            bumps: Vec::new(),
            bump_pts: 0,
            bump_spacing: 0.2_f64.max(cfg.resolution_m),
            half,
            platform_half: cfg.platform_size_m / 2.0,
        };
        match tile.kind {
            TerrainKind::Flat => {}
            TerrainKind::Bumps => {
                // Uniform noise amplitude 2–8 cm (legged_gym: random_uniform 5–10 cm).
                g.magnitude = 0.02 + 0.06 * d;
                g.bump_pts = (cfg.tile_size_m / g.bump_spacing).ceil() as usize + 1;
                g.bumps = (0..g.bump_pts * g.bump_pts)
                    .map(|_| rng.random_range(-g.magnitude..=g.magnitude))
                    .collect();
            }
            TerrainKind::Slopes => {
                // Pyramid slope, rise over run up to 0.4, randomly up or down.
                let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                g.magnitude = sign * 0.4 * d;
            }
            TerrainKind::StairsUp | TerrainKind::StairsDown => {
                // legged_gym: step height 0.05 + 0.18·d; we cap at 0.18 m for H1's legs.
                let h = 0.05 + 0.13 * d;
                g.magnitude = if tile.kind == TerrainKind::StairsUp {
                    h
                } else {
                    -h
                };
                g.length = 0.31;
            }
            TerrainKind::Obstacles => {
                let h = 0.05 + 0.15 * d;
                let count = 20;
                for _ in 0..count {
                    let w: f64 = rng.random_range(1.0..2.0);
                    let l: f64 = rng.random_range(1.0..2.0);
                    let x0 = rng.random_range(-half..half - w.min(half));
                    let y0 = rng.random_range(-half..half - l.min(half));
                    let height = rng.random_range(-h..=h);
                    g.boxes.push([x0, y0, x0 + w, y0 + l, height]);
                }
            }
            TerrainKind::Waves => {
                g.magnitude = 0.05 + 0.15 * d;
                let waves = rng.random_range(1..=3) as f64;
                g.length = cfg.tile_size_m / waves;
            }
        }
        g
    }

    /// Height (m) at tile-local (x, y).
    fn height(&self, x: f64, y: f64, cfg: &TerrainConfig) -> f64 {
        // Distance from the tile border toward the centre, and inside the platform?
        let edge = self.half - x.abs().max(y.abs());
        let on_platform = x.abs() <= self.platform_half && y.abs() <= self.platform_half;
        let to_platform = (self.half - self.platform_half).max(0.0);
        match self.kind {
            TerrainKind::Flat => 0.0,
            TerrainKind::Bumps => {
                if on_platform {
                    return 0.0;
                }
                let fx = (x + self.half) / self.bump_spacing;
                let fy = (y + self.half) / self.bump_spacing;
                let last = (self.bump_pts - 1) as f64;
                let (fx, fy) = (fx.clamp(0.0, last), fy.clamp(0.0, last));
                let c = (fx.floor() as usize).min(self.bump_pts - 2);
                let r = (fy.floor() as usize).min(self.bump_pts - 2);
                let (u, v) = (fx - c as f64, fy - r as f64);
                let b = |r: usize, c: usize| self.bumps[r * self.bump_pts + c];
                let h = (1.0 - v) * ((1.0 - u) * b(r, c) + u * b(r, c + 1))
                    + v * ((1.0 - u) * b(r + 1, c) + u * b(r + 1, c + 1));
                // Fade to zero at the tile border so neighbours join.
                h * (edge / cfg.resolution_m).clamp(0.0, 1.0)
            }
            TerrainKind::Slopes => self.magnitude * edge.min(to_platform).max(0.0),
            TerrainKind::StairsUp | TerrainKind::StairsDown => {
                let steps = (edge.min(to_platform).max(0.0) / self.length).floor();
                self.magnitude * steps
            }
            TerrainKind::Obstacles => {
                if on_platform || edge < cfg.resolution_m {
                    return 0.0;
                }
                self.boxes
                    .iter()
                    .rev()
                    .find(|b| x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3])
                    .map_or(0.0, |b| b[4])
            }
            TerrainKind::Waves => {
                let k = std::f64::consts::TAU / self.length;
                let fade = (edge / 1.0).clamp(0.0, 1.0);
                let platform_fade = if on_platform { 0.0 } else { 1.0 };
                0.5 * self.magnitude * ((k * x).sin() + (k * y).sin()) * fade * platform_fade
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> TerrainConfig {
        TerrainConfig {
            tiles_per_side: 3,
            ..TerrainConfig::default()
        }
    }

    #[test]
    fn heights_stay_within_config_and_borders_are_zero() {
        let cfg = cfg();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut map = Heightmap::flat(&cfg);
        for _ in 0..20 {
            let params = TerrainParams::sample(&cfg, &mut rng);
            map.generate(&cfg, &params);
            let (lo, hi) = map.min_max();
            assert!(
                lo >= -cfg.max_height_m && hi <= cfg.max_height_m,
                "{lo} {hi}"
            );
            // The spawn point, centre of the middle tile, is on a platform at height 0
            // for every kind but slopes/stairs (whose platform is raised or lowered).
            let centre = map.height_at(0.0, 0.0);
            assert!(centre.abs() <= cfg.max_height_m);
            // Tile borders (x = ±4 m lines) are at height 0 up to interpolation.
            assert!(
                map.height_at(4.0, 1.37).abs() < 1e-6,
                "{}",
                map.height_at(4.0, 1.37)
            );
        }
    }

    #[test]
    fn stairs_have_the_sampled_step_height() {
        let cfg = cfg();
        let mut map = Heightmap::flat(&cfg);
        let tile = TileParams {
            kind: TerrainKind::StairsUp,
            difficulty: 1.0,
        };
        let params = TerrainParams {
            seed: 1,
            tiles: vec![tile; 9],
        };
        map.generate(&cfg, &params);
        // Centre tile: edge at 4 m; steps every 0.31 m toward the centre, 0.18 m each.
        let h1 = map.height_at(-4.0 + 0.31 * 1.5, 0.0);
        let h2 = map.height_at(-4.0 + 0.31 * 2.5, 0.0);
        assert!((h2 - h1 - 0.18).abs() < 1e-5, "{h1} {h2}");
        let top = map.height_at(0.0, 0.0);
        let expected = (0.18 * ((4.0f64 - 1.0) / 0.31).floor()).min(cfg.max_height_m);
        assert!((top - expected).abs() < 1e-5, "{top} vs {expected}");
    }

    #[test]
    fn interpolation_is_linear_inside_triangles() {
        let cfg = cfg();
        let mut map = Heightmap::flat(&cfg);
        let n = map.n;
        // A plane h = 0.1·x + 0.2·y is reproduced exactly by any triangulation.
        for r in 0..n {
            for c in 0..n {
                let x = c as f64 * map.resolution_m - map.half_extent_m;
                let y = r as f64 * map.resolution_m - map.half_extent_m;
                map.heights[r * n + c] = (0.01 * x + 0.02 * y) as f32;
            }
        }
        for (x, y) in [(0.123, -3.21), (5.5, 5.55), (-11.9, 0.05)] {
            assert!((map.height_at(x, y) - (0.01 * x + 0.02 * y)).abs() < 1e-6);
        }
    }
}
