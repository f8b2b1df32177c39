//! libtorch has one random generator per process. Whoever seeds it and then draws from it
//! (weight initialization, training noise, dropout) must not interleave with another thread
//! doing the same, or "same seed → same numbers" breaks as soon as two runs share a process
//! (tests run in parallel threads). `seeded` holds the generator for the whole closure.
use std::sync::{Mutex, MutexGuard};

static TORCH_RNG: Mutex<()> = Mutex::new(());

/// libtorch's generator, seeded and held until the guard drops (for a whole test body).
pub fn hold(seed: i64) -> MutexGuard<'static, ()> {
    // A panic inside another holder leaves nothing to repair: the generator is reseeded here.
    let held = TORCH_RNG.lock().unwrap_or_else(|p| p.into_inner());
    tch::manual_seed(seed);
    held
}

/// Seeds libtorch's generator and runs `f` while no other `seeded` call can draw from it.
pub fn seeded<R>(seed: i64, f: impl FnOnce() -> R) -> R {
    let _held = hold(seed);
    f()
}

/// Builds a network whose weights are loaded over right after (a checkpoint's): its
/// throw-away initialization still draws from the one generator, so it too must hold it, or
/// a seeded run initializing in another thread of the process gets other numbers.
pub fn building_to_load<R>(build: impl FnOnce() -> R) -> R {
    seeded(0, build)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Tensor;

    #[test]
    fn the_same_seed_draws_the_same_numbers_under_contention() {
        let draw = || {
            seeded(5, || {
                Vec::<f32>::try_from(Tensor::randn([64], tch::kind::FLOAT_CPU)).unwrap()
            })
        };
        let want = draw();
        let handles: Vec<_> = (0..4)
            .map(|_| std::thread::spawn(move || (0..20).map(|_| draw()).collect::<Vec<_>>()))
            .collect();
        for h in handles {
            assert!(h.join().unwrap().iter().all(|v| *v == want));
        }
    }
}
