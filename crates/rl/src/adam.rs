//! Adam with its state in plain tensors, so a checkpoint holds the moments and `--resume`
//! continues bit for bit (tch's built-in optimizer cannot save its state). Optional coupled
//! L2 weight decay per parameter (PyTorch Adam's `weight_decay`).
use tch::Tensor;

pub struct Adam {
    pub params: Vec<(String, Tensor)>,
    pub m: Vec<Tensor>,
    pub v: Vec<Tensor>,
    pub weight_decay: Vec<f64>,
    pub step: i64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Adam {
    /// `params` sorted by name for a deterministic order; `wd(name)` gives each decay.
    pub fn new(mut params: Vec<(String, Tensor)>, wd: impl Fn(&str) -> f64) -> Adam {
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let m = params.iter().map(|(_, p)| p.zeros_like()).collect();
        let v = params.iter().map(|(_, p)| p.zeros_like()).collect();
        let weight_decay = params.iter().map(|(n, _)| wd(n)).collect();
        Adam {
            params,
            m,
            v,
            weight_decay,
            step: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.zero_();
            }
        }
    }

    /// Global gradient norm, clipped to `max_norm` (if > 0); returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f64) -> f64 {
        let mut total = 0.0;
        for (_, p) in &self.params {
            let g = p.grad();
            if g.defined() {
                total += g.square().sum(tch::Kind::Double).double_value(&[]);
            }
        }
        let norm = total.sqrt();
        if max_norm > 0.0 && norm > max_norm {
            let scale = max_norm / (norm + 1e-6);
            for (_, p) in &self.params {
                let mut g = p.grad();
                if g.defined() {
                    let _ = g.f_mul_scalar_(scale);
                }
            }
        }
        norm
    }

    pub fn step(&mut self, lr: f64) {
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let bc1 = 1.0 - b1.powi(self.step as i32);
        let bc2 = 1.0 - b2.powi(self.step as i32);
        tch::no_grad(|| {
            for (i, (_, p)) in self.params.iter_mut().enumerate() {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let g = if self.weight_decay[i] > 0.0 {
                    &g + &*p * self.weight_decay[i]
                } else {
                    g
                };
                let m = &mut self.m[i];
                let v = &mut self.v[i];
                let _ = m.f_mul_scalar_(b1).unwrap().f_add_(&(&g * (1.0 - b1)));
                let _ = v
                    .f_mul_scalar_(b2)
                    .unwrap()
                    .f_add_(&(g.square() * (1.0 - b2)));
                let denom = (&*v / bc2).sqrt() + self.eps;
                let update = &*m / bc1 / denom * lr;
                let _ = p.f_sub_(&update);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_adam_step_moves_each_weight_by_lr() {
        let p = Tensor::from_slice(&[1.0f32, -2.0]).set_requires_grad(true);
        let mut opt = Adam::new(vec![("w".into(), p.shallow_clone())], |_| 0.0);
        let loss = (&p * Tensor::from_slice(&[3.0f32, -0.5])).sum(tch::Kind::Float);
        loss.backward();
        opt.step(0.1);
        // Bias-corrected first step: Δ = −lr·sign(g).
        let got: Vec<f32> = Vec::try_from(&p.detach()).unwrap();
        assert!(
            (got[0] - 0.9).abs() < 1e-5 && (got[1] + 1.9).abs() < 1e-5,
            "{got:?}"
        );
    }
}
