//! The `drdp` binary: parses arguments and calls the library crates. Progress and logs go to
//! stderr; with `--json`, a single JSON object goes to stdout.
mod data_cmd;
mod dp_cmd;
mod expert_cmd;
mod expert_rank;
mod export_cmd;
mod motions_cmd;
mod play;
mod plot;
mod render_cmd;
mod signals;
mod sim_cmd;
mod study_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "drdp",
    version = concat!(env!("CARGO_PKG_VERSION"), " (", env!("DRDP_COMMIT"), ")"),
    about = "Diffusion policies for humanoid control from domain-randomized demonstrations"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The H1 simulation: model facts, rollouts, speed.
    Sim {
        #[command(subcommand)]
        command: sim_cmd::SimCommand,
    },
    /// The AMP expert: train (resumable) and evaluate.
    Expert {
        #[command(subcommand)]
        command: expert_cmd::ExpertCommand,
    },
    /// Collect demonstrations with the expert under one randomization setup (resumable).
    Collect(data_cmd::CollectArgs),
    /// Datasets: inspect, verify.
    Dataset {
        #[command(subcommand)]
        command: data_cmd::DatasetCommand,
    },
    /// The diffusion policy: train (resumable), evaluate, replay, bench.
    Dp {
        #[command(subcommand)]
        command: dp_cmd::DpCommand,
    },
    /// The study: collect → train → evaluate every cell of a preset's grid (resumable).
    Study(study_cmd::StudyArgs),
    /// The study's tables (Markdown, LaTeX, CSV) and plots, with the paper's numbers beside.
    Report(study_cmd::ReportArgs),
    /// Headless video of policies on a target (side by side), H.264 via ffmpeg.
    Render(render_cmd::RenderArgs),
    /// A live window on a policy at real time, steered from the keyboard (W/S A/D Q/E).
    Play(play::PlayArgs),
    /// Policies out of drdp: ONNX graphs with a JSON sidecar for robot-side programs.
    Export {
        #[command(subcommand)]
        command: export_cmd::ExportCommand,
    },
    /// Reference motions: synthesize, retarget BVH mocap, inspect clips.
    Motions {
        #[command(subcommand)]
        command: motions_cmd::MotionsCommand,
    },
}

fn main() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("DRDP_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,winit=error")),
        )
        .init();
    let cli = Cli::parse();
    // Before any worker thread exists, so all of them inherit it (see flush_denormals).
    drdp_rl::flush_denormals();
    let result = match cli.command {
        Command::Sim { command } => sim_cmd::run(command),
        Command::Motions { command } => motions_cmd::run(command),
        Command::Expert { command } => expert_cmd::run(command),
        Command::Collect(a) => data_cmd::run_collect(a),
        Command::Dp { command } => dp_cmd::run(command),
        Command::Dataset { command } => data_cmd::run_dataset(command),
        Command::Study(a) => study_cmd::run_study(a),
        Command::Render(a) => render_cmd::run(a),
        Command::Report(a) => study_cmd::run_report(a),
        Command::Export { command } => export_cmd::run(command),
        Command::Play(a) => play::run(a),
    };
    if let Err(e) = result {
        // One line: what failed and why, from the outermost context inwards.
        let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("drdp: error: {}", msg.join(": "));
        std::process::exit(1);
    }
}

/// Says on stderr that a config's bf16 switch (`key`) will be slow here: libtorch emulates bf16
/// products on a CPU without AVX-512-BF16 (see `drdp_nn::device::cpu_multiplies_bf16`).
fn warn_if_bf16_is_emulated(key: &str) {
    if !drdp_nn::device::cpu_multiplies_bf16() {
        eprintln!(
            "warning: {key} = true, but this CPU has no AVX-512-BF16: libtorch emulates the \
             bf16 products, ~20x slower than f32 (BENCHMARKS.md, session 40) - set {key} = \
             false on this machine"
        );
    }
}
