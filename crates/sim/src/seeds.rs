//! Seeds of independent random streams. Everything random in drdp is drawn from a generator
//! seeded by [`stream_seed`]`(run seed, stream, index)`, so a result depends on the config and
//! seed alone — not on the thread count, the order envs run in, or where a resumed job
//! restarted. The streams are named in [`stream`]; a new use of randomness takes a new one.

/// A well-mixed 64-bit seed for item `index` of stream `stream` under run seed `seed`
/// (SplitMix64's finalizer over a weighted sum of the three).
pub fn stream_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(stream.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(index.wrapping_mul(0x94D0_49BB_1331_11EB));
    z ^= z >> 30;
    z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 27;
    z = z.wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The named streams (their values are part of every saved result: never change one).
pub mod stream {
    /// Inside a vector env, env `i`'s episodes are stream `i` of the vector env's seed
    /// (index: the episode), so env indices `0..ENV_INDEX_LIMIT` are streams of their own.
    pub const ENV_INDEX_LIMIT: u64 = 1 << 20;
    /// The expert run's vector env (index 0) and its restarts at each checkpoint (index: the
    /// iteration), from the run seed. Shares the value 0 with env 0's stream, but of the run
    /// seed, not of a vector env's.
    pub const EXPERT_ENVS: u64 = 0;
    /// The discriminator's batches and instance noise of an expert iteration (index: the
    /// iteration).
    pub const DISC_BATCHES: u64 = 7;
    /// A collection's vector env for shard k (index: k), from the collection seed.
    pub const COLLECT_SHARDS: u64 = ENV_INDEX_LIMIT;
    /// Everything random in diffusion-training step `step` (index: the step).
    pub const DP_TRAIN_STEPS: u64 = 0xD1FF;
    /// The expert runner's own generator: exploration noise and minibatch order (index 1).
    pub const EXPERT_RUNNER: u64 = u64::MAX;
}
