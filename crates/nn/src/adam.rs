//! Adam with its state in plain tensors, so a checkpoint holds the moments and `--resume`
//! continues bit for bit (tch's built-in optimizer cannot save its state). Weight decay per
//! parameter, either coupled L2 (PyTorch `Adam`'s `weight_decay`: added to the gradient) or
//! decoupled (PyTorch `AdamW`: p ← p − lr·wd·p before the Adam step).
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
    /// AdamW's decoupled decay instead of L2 in the gradient.
    pub decoupled: bool,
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
            decoupled: false,
        }
    }

    /// PyTorch's `AdamW(params, betas, weight_decay)` (eps 1e−8), the same decay for every
    /// parameter.
    pub fn adamw(params: Vec<(String, Tensor)>, beta1: f64, beta2: f64, wd: f64) -> Adam {
        let mut a = Adam::new(params, |_| wd);
        a.beta1 = beta1;
        a.beta2 = beta2;
        a.decoupled = true;
        a
    }

    /// The moments as named tensors (`adam.m.<param>`, `adam.v.<param>`), for a checkpoint;
    /// the step count (`self.step`) goes into the caller's JSON state.
    pub fn moments(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(2 * self.params.len());
        for (i, (n, _)) in self.params.iter().enumerate() {
            out.push((format!("adam.m.{n}"), self.m[i].shallow_clone()));
            out.push((format!("adam.v.{n}"), self.v[i].shallow_clone()));
        }
        out
    }

    /// Restores what `moments` saved; `find(name)` looks a tensor up in the checkpoint.
    pub fn load_moments(
        &mut self,
        mut find: impl FnMut(&str) -> Option<Tensor>,
    ) -> Result<(), String> {
        for i in 0..self.params.len() {
            let n = self.params[i].0.clone();
            for (kind, dst) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                let key = format!("adam.{kind}.{n}");
                let src = find(&key).ok_or_else(|| format!("tensor `{key}` is missing"))?;
                if src.size() != dst.size() {
                    return Err(format!(
                        "tensor `{key}` has shape {:?}, expected {:?}",
                        src.size(),
                        dst.size()
                    ));
                }
                tch::no_grad(|| dst.copy_(&src));
            }
        }
        Ok(())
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
        self.clip_grad_norm_of(max_norm, |_| true)
    }

    /// `clip_grad_norm` over the parameters whose name `select` accepts only (one network of
    /// several sharing this optimizer); the others' gradients are left as they are.
    pub fn clip_grad_norm_of(&mut self, max_norm: f64, select: impl Fn(&str) -> bool) -> f64 {
        let chosen = || self.params.iter().filter(|(n, _)| select(n));
        let mut total = 0.0;
        for (_, p) in chosen() {
            let g = p.grad();
            if g.defined() {
                total += g.square().sum(tch::Kind::Double).double_value(&[]);
            }
        }
        let norm = total.sqrt();
        if max_norm > 0.0 && norm > max_norm {
            let scale = max_norm / (norm + 1e-6);
            for (_, p) in chosen() {
                let mut g = p.grad();
                if g.defined() {
                    let _ = g.f_mul_scalar_(scale);
                }
            }
        }
        norm
    }

    pub fn step(&mut self, lr: f64) {
        self.step_with(|_| Some(lr))
    }

    /// One step with a learning rate per parameter (`lr(name)`), e.g. a discriminator that
    /// learns at its own fixed rate beside a policy whose rate the KL adapts. A parameter
    /// whose rate is `None` sits this step out entirely — no move, no decay, its moments
    /// untouched (a zero gradient would still move it by its momentum); the bias correction
    /// counts the optimizer's steps, so such a parameter's is a little closer to 1.
    pub fn step_with(&mut self, lr: impl Fn(&str) -> Option<f64>) {
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let bc1 = 1.0 - b1.powi(self.step as i32);
        let bc2 = 1.0 - b2.powi(self.step as i32);
        tch::no_grad(|| {
            for (i, (name, p)) in self.params.iter_mut().enumerate() {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let Some(lr) = lr(name) else {
                    continue;
                };
                let wd = self.weight_decay[i];
                let g = if wd > 0.0 && !self.decoupled {
                    &g + &*p * wd
                } else {
                    g
                };
                if wd > 0.0 && self.decoupled {
                    let _ = p.f_mul_scalar_(1.0 - lr * wd);
                }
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
    fn adamw_decays_before_the_step_as_pytorch() {
        // PyTorch: p = 1.0, g = 0.5, lr 0.1, wd 0.01 → p·(1 − 0.001) − 0.1·sign(g) = 0.899.
        let p = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        let mut opt = Adam::adamw(vec![("w".into(), p.shallow_clone())], 0.9, 0.95, 0.01);
        (&p * 0.5).sum(tch::Kind::Float).backward();
        opt.step(0.1);
        let got = p.detach().double_value(&[0]);
        assert!((got - 0.899).abs() < 1e-6, "{got}");
        // The moments round-trip (the step count travels in the caller's JSON state).
        let st = opt.moments();
        let mut other = Adam::adamw(vec![("w".into(), p.detach().copy())], 0.9, 0.95, 0.01);
        other
            .load_moments(|k| {
                st.iter()
                    .find(|(n, _)| n == k)
                    .map(|(_, t)| t.shallow_clone())
            })
            .unwrap();
        assert_eq!(other.v[0].double_value(&[0]), opt.v[0].double_value(&[0]));
        assert_eq!(other.m[0].double_value(&[0]), opt.m[0].double_value(&[0]));
    }

    #[test]
    fn per_parameter_rates_and_clipping_leave_the_others_alone() {
        let a = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        let b = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        let mut opt = Adam::new(
            vec![
                ("a".into(), a.shallow_clone()),
                ("b".into(), b.shallow_clone()),
            ],
            |_| 0.0,
        );
        (&a * 30.0 + &b * 40.0).sum(tch::Kind::Float).backward();
        // Clipping `a` alone: its gradient 30 → 1, `b` keeps 40 (the global norm was 50).
        let norm = opt.clip_grad_norm_of(1.0, |n| n == "a");
        assert!((norm - 30.0).abs() < 1e-9, "{norm}");
        assert!((a.grad().double_value(&[0]) - 1.0).abs() < 1e-6);
        assert_eq!(b.grad().double_value(&[0]), 40.0);
        opt.step_with(|n| Some(if n == "a" { 0.1 } else { 0.01 }));
        assert!((a.detach().double_value(&[0]) - 0.9).abs() < 1e-6);
        assert!((b.detach().double_value(&[0]) - 0.99).abs() < 1e-6);
        // A step that `b` sits out: a zero gradient on `a` still moves it (momentum), `b`
        // stays where it was, weight decay or not.
        opt.zero_grad();
        let b_before = b.detach().double_value(&[0]);
        let a_before = a.detach().double_value(&[0]);
        opt.step_with(|n| if n == "a" { Some(0.1) } else { None });
        assert_eq!(b.detach().double_value(&[0]), b_before);
        assert!(a.detach().double_value(&[0]) < a_before);
    }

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
