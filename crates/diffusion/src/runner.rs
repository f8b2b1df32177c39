//! The diffusion-policy training run, twin of `drdp_rl::Runner`: a `Trainer` driven to its last
//! step in a run folder, with checkpoints (the EMA policy and the exact training state as one
//! commit), resume after a kill without losing or repeating a step, `metrics.jsonl`, periodic
//! evaluation through a hook the caller supplies (the simulator lives above this crate), a
//! stop request honoured at a step boundary (SIGTERM), and the completion marker last.
use crate::policy::add_checkpoint;
use crate::trainer::Trainer;
use drdp_run::atomic::Commit;
use drdp_run::metrics::{MetricsLog, METRICS_FILE};
use drdp_run::{marker, RunLock};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    #[error("{0}")]
    Run(#[from] drdp_run::RunError),
    #[error(transparent)]
    Checkpoint(#[from] crate::policy::CheckpointError),
    #[error(transparent)]
    Resume(#[from] crate::trainer::ResumeError),
    #[error("{0}")]
    Other(String),
}

/// How the run is kept.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Continue a run found in `out` (without it, one found there is an error).
    pub resume: bool,
    /// Checkpoint every this many steps (and at the last).
    pub checkpoint_every: u64,
    /// Evaluate (after a checkpoint) every this many steps; 0: never.
    pub eval_every: u64,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The last step is done, checkpointed and marked.
    Finished,
    /// A stop was requested: everything up to `step` is checkpointed.
    Stopped { step: u64 },
}

/// What the caller sees as the run goes.
pub enum Event<'a> {
    Step {
        step: u64,
        loss: f64,
    },
    /// The evaluation hook's fields at `step`, as logged.
    Evaluated {
        step: u64,
        fields: &'a Map<String, Value>,
    },
}

pub struct Runner {
    trainer: Trainer,
    opts: RunOptions,
    metrics: MetricsLog,
    losses: Vec<(f64, f64)>,
    _lock: RunLock,
}

impl Runner {
    /// Takes `opts.out` (locked for as long as the runner lives) and either resumes the run in
    /// it — the trainer's state restored, the metrics of the steps its checkpoint covers kept —
    /// or starts afresh.
    pub fn open(mut trainer: Trainer, opts: RunOptions) -> Result<Runner, RunnerError> {
        let lock = RunLock::acquire(&opts.out, "drdp dp train")?;
        let path = opts.out.join(METRICS_FILE);
        let mut losses = Vec::new();
        let metrics = if Trainer::has_state(&opts.out) {
            if !opts.resume {
                return Err(RunnerError::Other(format!(
                    "{} already holds a training run; pass --resume to continue it, or use another --out",
                    opts.out.display()
                )));
            }
            trainer.load_state(&opts.out)?;
            let step = trainer.step;
            let (log, kept) =
                MetricsLog::resume(&path, |v| v["step"].as_u64().unwrap_or(u64::MAX) <= step)?;
            losses.extend(
                kept.iter()
                    .filter_map(|v| Some((v["step"].as_u64()? as f64, v["loss"].as_f64()?))),
            );
            log
        } else {
            // A fresh run; an old completion marker must not survive it.
            marker::clear(&opts.out, marker::TRAIN_DONE)?;
            MetricsLog::fresh(&path)?
        };
        Ok(Runner {
            trainer,
            opts,
            metrics,
            losses,
            _lock: lock,
        })
    }

    pub fn trainer(&self) -> &Trainer {
        &self.trainer
    }

    pub fn out(&self) -> &Path {
        &self.opts.out
    }

    /// (step, loss) of every step so far, for the loss curve.
    pub fn losses(&self) -> &[(f64, f64)] {
        &self.losses
    }

    /// The metrics so far on disk, then the EMA policy and the resumable trainer state, as
    /// one commit (the four files are always of the same step).
    pub fn checkpoint(&mut self) -> Result<(), RunnerError> {
        self.metrics.flush()?;
        let mut commit = Commit::new(&self.opts.out)?;
        add_checkpoint(&self.trainer, &mut commit)?;
        self.trainer.add_state(&mut commit)?;
        commit.finish()?;
        Ok(())
    }

    /// Trains to the last step. `evaluate(out, step)` runs the checkpointed policy and returns
    /// the fields to log; `stop()` is asked before every step; `on_event` sees each step and
    /// evaluation.
    pub fn run(
        &mut self,
        evaluate: &mut dyn FnMut(&Path, u64) -> Result<Map<String, Value>, String>,
        stop: &dyn Fn() -> bool,
        on_event: &mut dyn FnMut(Event),
    ) -> Result<Outcome, RunnerError> {
        let steps = self.trainer.cfg.steps;
        let batch = self.trainer.cfg.batch;
        let t0 = Instant::now();
        let first = self.trainer.step + 1;
        for step in first..=steps {
            if stop() {
                // Preempted or out of time: keep every step done so far, then stop.
                self.checkpoint()?;
                return Ok(Outcome::Stopped {
                    step: self.trainer.step,
                });
            }
            let loss = self.trainer.train_step();
            if !loss.is_finite() {
                return Err(RunnerError::Other(format!(
                    "the loss became {loss} at step {step}; the last checkpoint in {} is kept",
                    self.opts.out.display()
                )));
            }
            self.losses.push((step as f64, loss));
            let done = (step - first + 1) as f64;
            self.metrics.append(&json!({"step": step, "loss": loss, "samples_per_s": done * batch as f64 / t0.elapsed().as_secs_f64()}))?;
            on_event(Event::Step { step, loss });
            let evaluating = self.opts.eval_every > 0 && step % self.opts.eval_every == 0;
            if step % self.opts.checkpoint_every == 0 || step == steps || evaluating {
                self.checkpoint()?;
            }
            if evaluating {
                let mut fields = evaluate(&self.opts.out, step).map_err(RunnerError::Other)?;
                fields.insert("step".into(), json!(step));
                self.metrics.append(&fields)?;
                on_event(Event::Evaluated {
                    step,
                    fields: &fields,
                });
            }
        }
        // The study's completion marker: the last step's checkpoint is on disk.
        marker::set(
            &self.opts.out,
            marker::TRAIN_DONE,
            &json!({"steps": steps, "seconds": t0.elapsed().as_secs_f64()}),
        )?;
        Ok(Outcome::Finished)
    }
}
