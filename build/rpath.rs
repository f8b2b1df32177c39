//! Shared build script: embeds an rpath to the MuJoCo library folder so binaries, tests and
//! benches run without LD_LIBRARY_PATH, and records where `.deps/` is for asset lookup.
pub fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=DRDP_DEPS_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        if !std::path::Path::new(&dir).join("libmujoco.so").exists() {
            println!(
                "cargo::warning=MuJoCo not found in {dir}: run `make deps` (python3 scripts/deps.py) first"
            );
        }
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    // libtorch (tch): its lib folder also holds the CUDA runtime libraries libtorch_cpu loads.
    println!("cargo::rerun-if-env-changed=LIBTORCH");
    if let Ok(dir) = std::env::var("LIBTORCH") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}/lib");
    }
    let deps = std::env::var("DRDP_DEPS_DIR").unwrap_or_else(|_| ".deps".into());
    println!("cargo::rustc-env=DRDP_DEPS_DIR_BUILD={deps}");
}
