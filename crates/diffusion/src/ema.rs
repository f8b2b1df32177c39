//! Exponential moving average of the weights with diffusers' warm-up:
//! decay(step) = min(max_decay, 1 − (1 + step)^−power), 0 before the first step.
use tch::{nn, Tensor};

pub fn ema_decay(step: u64, power: f64, max_decay: f64) -> f64 {
    if step == 0 {
        return 0.0;
    }
    (1.0 - (1.0 + step as f64).powf(-power)).clamp(0.0, max_decay)
}

pub struct Ema {
    /// (name, shadow) sorted by name.
    pub shadow: Vec<(String, Tensor)>,
    pub power: f64,
    pub max_decay: f64,
    pub step: u64,
}

impl Ema {
    pub fn new(vs: &nn::VarStore, power: f64, max_decay: f64) -> Ema {
        let mut shadow: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .map(|(n, t)| (n, t.detach().copy()))
            .collect();
        shadow.sort_by(|a, b| a.0.cmp(&b.0));
        Ema {
            shadow,
            power,
            max_decay,
            step: 0,
        }
    }

    /// shadow ← d·shadow + (1 − d)·weights, after an optimizer step.
    pub fn update(&mut self, vs: &nn::VarStore) {
        self.step += 1;
        let d = ema_decay(self.step, self.power, self.max_decay);
        let vars = vs.variables();
        tch::no_grad(|| {
            for (name, s) in self.shadow.iter_mut() {
                let w = &vars[name];
                let new = &*s * d + w * (1.0 - d);
                s.copy_(&new);
            }
        });
    }

    /// Copies the averaged weights into `vs` (e.g. an inference model).
    pub fn copy_to(&self, vs: &mut nn::VarStore) {
        let mut vars = vs.variables();
        tch::no_grad(|| {
            for (name, s) in &self.shadow {
                if let Some(v) = vars.get_mut(name) {
                    v.copy_(s);
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decay_warms_up_to_its_cap() {
        assert_eq!(ema_decay(0, 0.75, 0.9999), 0.0);
        assert!((ema_decay(1, 0.75, 0.9999) - (1.0 - 2f64.powf(-0.75))).abs() < 1e-12);
        assert!((ema_decay(15, 0.75, 0.9999) - (1.0 - 16f64.powf(-0.75))).abs() < 1e-12);
        assert_eq!(ema_decay(1_000_000_000, 0.75, 0.9999), 0.9999);
    }

    #[test]
    fn shadow_follows_the_average() {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let mut w = vs.root().var("w", &[1], nn::Init::Const(0.0));
        let mut ema = Ema::new(&vs, 0.75, 0.9999);
        tch::no_grad(|| w.copy_(&Tensor::from_slice(&[1.0f32])));
        ema.update(&vs);
        let d = ema_decay(1, 0.75, 0.9999);
        assert!((ema.shadow[0].1.double_value(&[0]) - (1.0 - d)).abs() < 1e-6);
    }
}
