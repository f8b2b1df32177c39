//! A real learning test, kept fast: PPO must learn a contextual continuous-control task
//! (action a*(x) = (x₀, −x₁) for a random context x) within a bounded number of steps.
use drdp_rl::config::PpoConfig;
use drdp_rl::learner::Learner;
use drdp_rl::storage::RolloutStorage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn target(x: &[f32]) -> [f32; 2] {
    [x[0], -x[1]]
}

/// The toy tasks' PPO: 64 one-step envs × 8 steps, a 32-32 actor, a fast rate, σ₀ 0.5.
fn small_toy_ppo() -> PpoConfig {
    PpoConfig {
        num_envs: 64,
        steps_per_env: 8,
        hidden: vec![32, 32],
        learning_rate: 3e-3,
        entropy_coef: 0.0,
        init_noise_std: 0.5,
        ..PpoConfig::default()
    }
}

fn mse_of_mean(learner: &Learner, rng: &mut ChaCha8Rng) -> f32 {
    let xs: Vec<f32> = (0..256).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mu = learner.mean_actions(&xs);
    xs.chunks(2)
        .zip(mu.chunks(2))
        .map(|(x, m)| {
            let t = target(x);
            (m[0] - t[0]).powi(2) + (m[1] - t[1]).powi(2)
        })
        .sum::<f32>()
        / 128.0
}

/// Fills `st` with one-step episodes on random contexts x ∈ [−1, 1]²: actions mean + σ·noise
/// (no noise with `explore` off), reward `reward(x, a)`; with `mirrored`, also records the
/// mirror images of the contexts (coordinates swapped) for the symmetry loss.
fn fill_rollouts(
    learner: &Learner,
    st: &mut RolloutStorage,
    rng: &mut ChaCha8Rng,
    reward: impl Fn(&[f32], &[f32]) -> f32,
    explore: bool,
    mirrored: bool,
) {
    let uniform = |rng: &mut ChaCha8Rng| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
    fill_rollouts_from(learner, st, rng, uniform, reward, explore, mirrored);
}

/// `fill_rollouts` with the contexts drawn by `context`.
fn fill_rollouts_from(
    learner: &Learner,
    st: &mut RolloutStorage,
    rng: &mut ChaCha8Rng,
    context: impl Fn(&mut ChaCha8Rng) -> [f32; 2],
    reward: impl Fn(&[f32], &[f32]) -> f32,
    explore: bool,
    mirrored: bool,
) {
    let n = st.envs;
    st.clear();
    for _ in 0..st.steps {
        let obs: Vec<f32> = (0..n).flat_map(|_| context(&mut *rng)).collect();
        let noise: Vec<f32> = (0..n * 2)
            .map(|_| {
                if explore {
                    StandardNormal.sample(&mut *rng)
                } else {
                    0.0
                }
            })
            .collect();
        let out = learner.act(&obs, &obs, &noise);
        let rewards: Vec<f32> = obs
            .chunks(2)
            .zip(out.actions.chunks(2))
            .map(|(x, a)| reward(x, a))
            .collect();
        if mirrored {
            let swapped: Vec<f32> = obs.chunks(2).flat_map(|x| [x[1], x[0]]).collect();
            st.record_mirrored_obs(&swapped);
        }
        st.push(
            &obs,
            &obs,
            &out.actions,
            &out.log_probs,
            &out.values,
            &out.means,
            &rewards,
            &vec![1u8; n],
        );
    }
    st.compute_returns(&vec![0.0; n], 0.99, 0.95);
}

#[test]
fn ppo_learns_a_contextual_control_task() {
    tch::set_num_threads(1);
    let cfg = small_toy_ppo();
    let mut learner = Learner::new(2, 2, 2, &cfg, None, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut eval_rng = ChaCha8Rng::seed_from_u64(1);
    let before = mse_of_mean(&learner, &mut eval_rng);
    let mut st = RolloutStorage::new(cfg.steps_per_env, cfg.num_envs, 2, 2, 2);
    for _ in 0..60 {
        let reward = |x: &[f32], a: &[f32]| {
            let t = target(x);
            -((a[0] - t[0]).powi(2) + (a[1] - t[1]).powi(2))
        };
        fill_rollouts(&learner, &mut st, &mut rng, reward, true, false);
        learner.update(&st, &mut rng, None);
    }
    let after = mse_of_mean(&learner, &mut eval_rng);
    assert!(before > 0.3, "untrained error {before}");
    assert!(after < 0.05, "PPO did not learn: error {before} → {after}");
}

/// Mean ‖μ(M·x) − M·μ(x)‖² over random contexts, M swapping the two coordinates.
fn mirror_error(learner: &Learner, rng: &mut ChaCha8Rng) -> f32 {
    let xs: Vec<f32> = (0..256).map(|_| rng.random_range(-1.0..1.0)).collect();
    let swapped: Vec<f32> = xs.chunks(2).flat_map(|x| [x[1], x[0]]).collect();
    let (mu, mu_m) = (learner.mean_actions(&xs), learner.mean_actions(&swapped));
    mu.chunks(2)
        .zip(mu_m.chunks(2))
        .map(|(m, mm)| (mm[0] - m[1]).powi(2) + (mm[1] - m[0]).powi(2))
        .sum::<f32>()
        / 128.0
}

/// With no reward signal the only thing to learn is the mirror loss: it must make a random
/// actor equivariant under the map (and without the loss the actor must stay as it was).
#[test]
fn symmetry_loss_makes_the_actor_equivariant() {
    tch::set_num_threads(1);
    let run = |coef: f64| {
        let cfg = PpoConfig {
            steps_per_env: 4,
            desired_kl: 0.0,
            symmetry_coef: coef,
            ..small_toy_ppo()
        };
        let mut learner = Learner::new(2, 2, 2, &cfg, None, 0);
        learner.set_action_mirror(&[1, 0], &[1.0, 1.0]);
        // The actor's output layer starts near zero (trivially symmetric): randomize it.
        drdp_nn::seeded(2, || {
            let mut vars: Vec<_> = learner.vs.variables().into_iter().collect();
            vars.sort_by(|a, b| a.0.cmp(&b.0)); // a HashMap: fix the order of the draws
            for (name, mut p) in vars {
                if name.starts_with("actor.") {
                    tch::no_grad(|| p.copy_(&(p.randn_like() * 0.3)));
                }
            }
        });
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let before = mirror_error(&learner, &mut ChaCha8Rng::seed_from_u64(1));
        let mut st = RolloutStorage::new(cfg.steps_per_env, cfg.num_envs, 2, 2, 2);
        for _ in 0..30 {
            fill_rollouts(&learner, &mut st, &mut rng, |_, _| 0.0, false, true);
            let stats = learner.update(&st, &mut rng, None);
            assert_eq!(stats.symmetry_loss > 0.0, coef > 0.0);
        }
        (
            before,
            mirror_error(&learner, &mut ChaCha8Rng::seed_from_u64(1)),
        )
    };
    let (before, after) = run(1.0);
    assert!(
        before > 1e-3,
        "a random actor is already symmetric: {before}"
    );
    assert!(after < 0.05 * before, "mirror error {before} → {after}");
    let (before_off, after_off) = run(0.0);
    assert_eq!(before_off, before);
    assert!(
        after_off > 0.5 * before_off,
        "{before_off} → {after_off} without the loss"
    );
}

/// Flattened weights of the parameters whose names start with `prefix`, in name order.
fn weights(learner: &Learner, prefix: &str) -> Vec<f32> {
    let vars = learner.vs.variables();
    let mut names: Vec<&String> = vars.keys().filter(|n| n.starts_with(prefix)).collect();
    names.sort();
    names
        .iter()
        .flat_map(|n| Vec::<f32>::try_from(&vars[*n].flatten(0, -1)).unwrap())
        .collect()
}

/// After one PPO + AMP update on a toy task, with the discriminator's gradient penalty
/// weighted `penalty` and its learning rate `disc_lr` (0: shared with PPO): the actor's
/// weights, and the largest change of any discriminator weight over the update's steps.
fn after_one_amp_update(disc_lr: f64, penalty: f64) -> (Vec<f32>, f32, usize) {
    let (w, moved, steps, _) = after_one_amp_update_with(disc_lr, penalty, 0, false);
    (w, moved, steps)
}

/// As `after_one_amp_update`, with the discriminator stepping `disc_steps` times (0: at
/// every minibatch step), and its update's stats. With `clean_swapped` each batch's
/// noise-free rows (`DiscBatch::clean`) are its expert rows as the policy's and its policy
/// rows as the expert's, which tells the clean accuracies' wiring apart from the noisy ones.
fn after_one_amp_update_with(
    disc_lr: f64,
    penalty: f64,
    disc_steps: usize,
    clean_swapped: bool,
) -> (Vec<f32>, f32, usize, drdp_rl::learner::UpdateStats) {
    use drdp_rl::config::AmpConfig;
    let cfg = PpoConfig {
        num_envs: 32,
        steps_per_env: 4,
        hidden: vec![16, 16],
        ..PpoConfig::default()
    };
    let amp = AmpConfig {
        disc_hidden: vec![16],
        grad_penalty: penalty,
        disc_learning_rate: disc_lr,
        disc_steps,
        ..AmpConfig::default()
    };
    let mut learner = Learner::new(2, 2, 2, &cfg, Some((&amp, 4)), 0);
    let disc_before = weights(&learner, "disc.");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut st = RolloutStorage::new(cfg.steps_per_env, cfg.num_envs, 2, 2, 2);
    fill_rollouts(
        &learner,
        &mut st,
        &mut rng,
        |x, a| -(a[0] - x[0]).abs(),
        true,
        false,
    );
    let mut pair_rng = ChaCha8Rng::seed_from_u64(4);
    let mut sample = |n: usize| {
        let mut draw = |shift: f32| -> Vec<f32> {
            (0..n * 4)
                .map(|_| pair_rng.random_range(-1.0..1.0f32) * 3.0 + shift)
                .collect()
        };
        let (policy, expert) = (draw(-1.0), draw(1.0));
        let clean = clean_swapped.then(|| (expert.clone(), policy.clone()));
        drdp_rl::learner::DiscBatch {
            policy,
            expert,
            clean,
        }
    };
    let stats = learner.update(&st, &mut rng, Some(&mut sample));
    let disc_move = weights(&learner, "disc.")
        .iter()
        .zip(&disc_before)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    (
        weights(&learner, "actor."),
        disc_move,
        cfg.epochs * cfg.minibatches,
        stats,
    )
}

#[test]
fn a_separate_discriminator_rate_frees_the_ppo_step_from_the_discriminator() {
    tch::set_num_threads(1);
    // Shared (the old behaviour): the global clip spans both networks, so a larger penalty
    // gradient on the discriminator shrinks the actor's step.
    let (a, _, _) = after_one_amp_update(0.0, 1.0);
    let (b, shared_move, _) = after_one_amp_update(0.0, 1e4);
    assert_ne!(a, b, "shared clipping: the penalty should reach the actor");
    // Separate rate: the actor's update is the same whatever the discriminator's loss, and
    // the discriminator moves at its own (here 100× smaller) rate: Adam steps ≲ lr each.
    let (c, _, _) = after_one_amp_update(1e-5, 1.0);
    let (d, own_move, steps) = after_one_amp_update(1e-5, 1e4);
    assert_eq!(
        c, d,
        "separate rate: the discriminator leaked into the PPO step"
    );
    assert!(
        own_move > 0.0 && own_move <= 3.0 * 1e-5 * steps as f32,
        "{own_move}"
    );
    assert!(shared_move > 10.0 * own_move, "{shared_move} vs {own_move}");
}

#[test]
fn fewer_discriminator_steps_move_it_less_and_leave_the_actor_alone() {
    tch::set_num_threads(1);
    // With its own rate, the actor's update does not depend on how often D steps.
    let (all, all_move, steps, _) = after_one_amp_update_with(1e-3, 1.0, 0, false);
    let (one, one_move, _, _) = after_one_amp_update_with(1e-3, 1.0, 1, false);
    assert!(steps > 1);
    assert_eq!(
        all, one,
        "the discriminator's step count leaked into the PPO step"
    );
    // One Adam step moves a weight by ≲ lr (bias-corrected first step: exactly lr·sign g);
    // every step of the update moves it further.
    assert!(one_move > 0.0 && one_move <= 1.0001e-3, "{one_move}");
    assert!(all_move > 1.5 * one_move, "{all_move} vs {one_move}");
}

/// Mirror data augmentation hands what PPO learns on one side to the other: contexts come
/// only from the half x₀ > 0 > x₁, the task a*(x) = (x₀², x₁²) is equivariant under the swap
/// of the coordinates, and the actor is judged on the mirrored half it never visits.
#[test]
fn symmetry_augmentation_teaches_the_mirrored_half() {
    tch::set_num_threads(1);
    let target = |x: &[f32]| [x[0] * x[0], x[1] * x[1]];
    let half = |rng: &mut ChaCha8Rng| [rng.random_range(0.3..1.0), rng.random_range(-1.0..-0.3)];
    let error_on_mirrored_half = |learner: &Learner| {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let xs: Vec<f32> = (0..128).flat_map(|_| half(&mut rng)).rev().collect();
        let mu = learner.mean_actions(&xs);
        xs.chunks(2)
            .zip(mu.chunks(2))
            .map(|(x, m)| {
                assert!(x[0] < 0.0 && x[1] > 0.0);
                let t = target(x);
                (m[0] - t[0]).powi(2) + (m[1] - t[1]).powi(2)
            })
            .sum::<f32>()
            / 128.0
    };
    let run = |augment: bool| {
        let cfg = PpoConfig {
            symmetry_augmentation: augment,
            ..small_toy_ppo()
        };
        let mut learner = Learner::new(2, 2, 2, &cfg, None, 0);
        learner.set_action_mirror(&[1, 0], &[1.0, 1.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut st = RolloutStorage::new(cfg.steps_per_env, cfg.num_envs, 2, 2, 2);
        let mut mirrored_surrogate = 0.0;
        for _ in 0..60 {
            let reward = |x: &[f32], a: &[f32]| {
                let t = target(x);
                -((a[0] - t[0]).powi(2) + (a[1] - t[1]).powi(2))
            };
            fill_rollouts_from(&learner, &mut st, &mut rng, half, reward, true, true);
            mirrored_surrogate += learner.update(&st, &mut rng, None).mirrored_surrogate.abs();
        }
        (error_on_mirrored_half(&learner), mirrored_surrogate)
    };
    let (with, sur_with) = run(true);
    let (without, sur_without) = run(false);
    assert!(
        sur_with > 0.0 && sur_without == 0.0,
        "{sur_with} {sur_without}"
    );
    assert!(
        with < 0.05,
        "mirrored half's error with augmentation {with}"
    );
    assert!(
        with < 0.3 * without,
        "augmentation {with} against none {without}"
    );
}

#[test]
fn the_discriminator_s_accuracies_are_logged_on_the_noise_free_rows_too() {
    tch::set_num_threads(1);
    // No noise-free rows (no instance noise): the clean accuracies are the trained-on ones.
    let (.., plain) = after_one_amp_update_with(1e-3, 1.0, 0, false);
    assert_eq!(
        (
            plain.disc_policy_accuracy_clean,
            plain.disc_expert_accuracy_clean
        ),
        (plain.disc_policy_accuracy, plain.disc_expert_accuracy)
    );
    // The classes swapped in the clean rows: the same discriminator, judged on them before
    // each step, calls a clean policy row "policy" exactly where it calls that row, as an
    // expert row, "not expert".
    let (.., s) = after_one_amp_update_with(1e-3, 1.0, 0, true);
    // (The toy's discriminator leans to one side, so the noisy figures alone would not
    // satisfy the checks below: a clean figure copied from the noisy ones fails them.)
    assert!(
        (s.disc_policy_accuracy - (1.0 - s.disc_expert_accuracy)).abs() > 0.05,
        "{s:?}"
    );
    assert!(
        (s.disc_policy_accuracy_clean - (1.0 - s.disc_expert_accuracy)).abs() < 1e-9,
        "{s:?}"
    );
    assert!(
        (s.disc_expert_accuracy_clean - (1.0 - s.disc_policy_accuracy)).abs() < 1e-9,
        "{s:?}"
    );
}
