//! Learning-rate schedule: linear warm-up, then cosine decay to 0 (diffusers'
//! `get_cosine_schedule_with_warmup`).
pub fn cosine_with_warmup(step: u64, warmup: u64, total: u64, base_lr: f64) -> f64 {
    if step < warmup {
        return base_lr * step as f64 / warmup.max(1) as f64;
    }
    let progress = (step - warmup) as f64 / (total.saturating_sub(warmup)).max(1) as f64;
    base_lr * 0.5 * (1.0 + (std::f64::consts::PI * progress.min(1.0)).cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warms_up_then_decays() {
        assert_eq!(cosine_with_warmup(0, 10, 110, 1e-4), 0.0);
        assert!((cosine_with_warmup(5, 10, 110, 1e-4) - 5e-5).abs() < 1e-15);
        assert!((cosine_with_warmup(10, 10, 110, 1e-4) - 1e-4).abs() < 1e-15);
        assert!((cosine_with_warmup(60, 10, 110, 1e-4) - 5e-5).abs() < 1e-12);
        assert!(cosine_with_warmup(110, 10, 110, 1e-4).abs() < 1e-15);
    }
}
