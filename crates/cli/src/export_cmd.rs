//! `drdp export onnx`: a policy out of drdp as an ONNX graph plus its JSON sidecar.
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub enum ExportCommand {
    /// ONNX (opset 17) + a JSON sidecar: `expert:DIR` → the actor with its observation
    /// normalizer; `dp:DIR` → the denoiser, and for an x₀-model also `<out>-onestep.onnx`.
    Onnx(OnnxArgs),
}

#[derive(Args)]
pub struct OnnxArgs {
    /// expert:DIR (e.g. expert:models/expert-h1) or dp:DIR (a `drdp dp train` folder).
    #[arg(long)]
    policy: String,
    /// The graph file to write (the sidecar goes beside it, `.json`).
    #[arg(long)]
    out: PathBuf,
    /// DDIM steps the diffusion policy's sidecar lists timesteps for.
    #[arg(long, default_value_t = 10)]
    ddim_steps: usize,
    /// Actions executed per plan (receding horizon), written into the sidecar.
    #[arg(long, default_value_t = 1)]
    n_action: usize,
    /// The robot interface (action scale, default pose, gains) for a diffusion policy's
    /// sidecar: an env TOML (default: the H1 task with the control block the policy was
    /// trained under, recorded in its config.json).
    #[arg(long)]
    env_config: Option<PathBuf>,
    /// Also write `<graph>.samples.json`: this many random inputs and drdp's own outputs for
    /// them (what `bench/onnx_parity.py` compares ONNX Runtime against).
    #[arg(long, default_value_t = 0)]
    samples: usize,
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: ExportCommand) -> Result<()> {
    match cmd {
        ExportCommand::Onnx(a) => onnx(a),
    }
}

fn onnx(a: OnnxArgs) -> Result<()> {
    if a.out.extension().and_then(|e| e.to_str()) != Some("onnx") {
        bail!("--out {}: name the graph file `*.onnx`", a.out.display());
    }
    let (kind, dir) = a.policy.split_once(':').unwrap_or((a.policy.as_str(), ""));
    if dir.is_empty() {
        bail!("--policy {}: use expert:DIR or dp:DIR", a.policy);
    }
    let dir = Path::new(dir);
    let ctx = || format!("--policy {}", a.policy);
    let written = match kind {
        "expert" => {
            let w = drdp_export::export_expert(dir, &a.out).with_context(ctx)?;
            if a.samples > 0 {
                let s = drdp_export::reference::expert(dir, a.samples, 0).with_context(ctx)?;
                write_samples(&w.onnx, &s)?;
            }
            vec![w]
        }
        "dp" => {
            let env = match &a.env_config {
                Some(p) => Some(drdp_sim::SimConfig::from_file(p)?),
                None => None,
            };
            let w = drdp_export::export_dp(dir, &a.out, a.ddim_steps, a.n_action, env.as_ref())
                .with_context(ctx)?;
            if a.samples > 0 {
                let (den, step) =
                    drdp_export::reference::dp(dir, a.samples, 0).with_context(ctx)?;
                write_samples(&w.denoiser.onnx, &den)?;
                if let (Some(o), Some(s)) = (&w.one_step, step) {
                    write_samples(&o.onnx, &s)?;
                }
            }
            std::iter::once(w.denoiser).chain(w.one_step).collect()
        }
        other => bail!(
            "--policy {}: unknown kind `{other}`; use expert:DIR or dp:DIR",
            a.policy
        ),
    };
    if a.json {
        let files: Vec<_> = written
            .iter()
            .map(|w| serde_json::json!({"onnx": w.onnx, "sidecar": w.sidecar, "bytes": w.bytes}))
            .collect();
        println!("{}", serde_json::json!({ "written": files }));
    } else {
        for w in &written {
            eprintln!(
                "wrote {} ({:.1} KB) and {}",
                w.onnx.display(),
                w.bytes as f64 / 1024.0,
                w.sidecar.display()
            );
        }
    }
    Ok(())
}

fn write_samples(onnx: &Path, s: &drdp_export::reference::Sample) -> Result<()> {
    let p = onnx.with_extension("samples.json");
    let text = serde_json::to_string(s)?;
    drdp_run::atomic::write_file(&p, text.as_bytes())?;
    eprintln!("wrote {}", p.display());
    Ok(())
}
