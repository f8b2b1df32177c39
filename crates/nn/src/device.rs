//! Choosing where libtorch computes: `cpu`, `cuda` or `auto` (CUDA when a GPU is usable).
//!
//! The binary links only `libtorch_cpu`, so it runs on machines without CUDA. The CUDA backend
//! (`libtorch_cuda.so`, from the same torch wheel, and the CUDA libraries `make deps GPU=1`
//! fetches) is loaded on demand, process-wide, before the first CUDA call: its static
//! initializers register the backend with libtorch.
use std::ffi::{CStr, CString};
use std::path::PathBuf;
use tch::Device;

fn libtorch_lib_dir() -> PathBuf {
    if let Ok(d) = std::env::var("LIBTORCH") {
        return PathBuf::from(d).join("lib");
    }
    let deps = std::env::var("DRDP_DEPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("DRDP_DEPS_DIR_BUILD")));
    deps.join("libtorch").join("lib")
}

/// dlopen(libtorch_cuda.so, RTLD_NOW | RTLD_GLOBAL); the loader's message on failure.
fn load_cuda_backend() -> Result<(), String> {
    let path = libtorch_lib_dir().join("libtorch_cuda.so");
    let c = CString::new(path.display().to_string()).map_err(|e| e.to_string())?;
    // SAFETY: a plain dlopen of a library built for this libtorch; kept loaded for the process.
    let h = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_GLOBAL) };
    if h.is_null() {
        // SAFETY: dlerror returns a NUL-terminated string owned by the loader (or null).
        let msg = unsafe {
            let e = libc::dlerror();
            if e.is_null() {
                "unknown error".to_string()
            } else {
                CStr::from_ptr(e).to_string_lossy().into_owned()
            }
        };
        return Err(format!("{}: {msg}", path.display()));
    }
    Ok(())
}

/// Parses `cpu`, `cuda` (or `cuda:N`) or `auto`. `auto` falls back to the CPU, quietly, when
/// the CUDA backend or a GPU is missing; `cuda` says why it cannot be used.
pub fn select(spec: &str) -> Result<Device, String> {
    let index = match spec {
        "cpu" => return Ok(Device::Cpu),
        "auto" | "cuda" => 0,
        s if s.starts_with("cuda:") => s[5..]
            .parse::<usize>()
            .map_err(|_| format!("--device {s}: expected cuda:N"))?,
        other => {
            return Err(format!(
                "--device {other}: choose cpu, cuda, cuda:N or auto"
            ))
        }
    };
    let loaded = load_cuda_backend();
    let usable =
        loaded.is_ok() && tch::Cuda::is_available() && (index as i64) < tch::Cuda::device_count();
    match (spec, usable) {
        (_, true) => Ok(Device::Cuda(index)),
        ("auto", false) => Ok(Device::Cpu),
        (_, false) => Err(match loaded {
            Err(e) => format!(
                "--device {spec}: the CUDA backend did not load ({e}); run `make deps GPU=1` for the CUDA libraries"
            ),
            Ok(()) => format!(
                "--device {spec}: libtorch sees {} CUDA device(s) (driver or GPU missing?)",
                tch::Cuda::device_count()
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_and_bad_names() {
        assert_eq!(select("cpu"), Ok(Device::Cpu));
        assert!(select("gpu").unwrap_err().contains("choose cpu, cuda"));
        assert!(select("cuda:x").unwrap_err().contains("cuda:N"));
        // `auto` always yields something usable; `cuda` either works or explains itself.
        let auto = select("auto").unwrap();
        match select("cuda") {
            Ok(d) => assert_eq!(d, auto),
            Err(e) => {
                assert_eq!(auto, Device::Cpu);
                assert!(e.contains("--device cuda"), "{e}");
            }
        }
    }
}

/// Whether this CPU multiplies bf16 in hardware (AVX-512-BF16; every AMX CPU has it too), the
/// case the `bf16_matmul` switches (`ppo.bf16_matmul`, `dp train`'s `bf16_matmul`) are for on
/// the CPU. Without it libtorch emulates the bf16 products, ~20x slower than f32
/// (`mlp_step_bench` under `ONEDNN_MAX_CPU_ISA=AVX2`, BENCHMARKS.md session 40).
pub fn cpu_multiplies_bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        true
    }
}
