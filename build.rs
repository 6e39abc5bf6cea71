//! Build-time facts the project itself needs (`vendor/ipopt-sys` finds and links Ipopt):
//! the Ipopt version, read from `IpoptConfig.h` beside the headers ipopt-sys compiled against
//! (`DEP_IPOPT_INCLUDE`), baked in as `DMOC_IPOPT_VERSION` for `dmoc --version`.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=DEP_IPOPT_INCLUDE");
    let include = std::env::var_os("DEP_IPOPT_INCLUDE").map(PathBuf::from);
    let header = include.map(|d| d.join("coin").join("IpoptConfig.h"));
    let version = header
        .as_ref()
        .and_then(|h| {
            println!("cargo:rerun-if-changed={}", h.display());
            std::fs::read_to_string(h).ok()
        })
        .and_then(|text| {
            text.lines().find_map(|l| {
                let rest = l.trim().strip_prefix("#define IPOPT_VERSION ")?;
                Some(rest.trim().trim_matches('"').to_string())
            })
        })
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=DMOC_IPOPT_VERSION={version}");
}
