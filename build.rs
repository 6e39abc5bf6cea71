//! Build-time checks the project itself needs (ipopt-sys does the actual linking):
//! - a clear message naming the Debian package when Ipopt's headers or library are missing;
//! - the Ipopt version, read from `IpoptConfig.h`, baked in as `DMOC_IPOPT_VERSION`.

use std::path::Path;

const HEADER_DIRS: &[&str] = &["/usr/include/coin", "/usr/local/include/coin"];
const LIB_DIRS: &[&str] = &["/usr/lib", "/usr/lib/x86_64-linux-gnu", "/usr/local/lib"];

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let header = HEADER_DIRS
        .iter()
        .map(|d| Path::new(d).join("IpoptConfig.h"))
        .find(|p| p.exists());
    let lib = LIB_DIRS
        .iter()
        .map(|d| Path::new(d).join("libipopt.so"))
        .find(|p| p.exists());
    let (Some(header), Some(_lib)) = (header, lib) else {
        panic!(
            "\n\ndmoc: Ipopt was not found (looked for IpoptConfig.h in {HEADER_DIRS:?} and \
             libipopt.so in {LIB_DIRS:?}).\nOn Debian/Ubuntu install it with:\n    \
             sudo apt-get install coinor-libipopt-dev cmake libclang-dev pkg-config\n\
             or run `make deps` from the project root.\n"
        );
    };
    println!("cargo:rerun-if-changed={}", header.display());
    let text = std::fs::read_to_string(&header).unwrap_or_default();
    let version = text
        .lines()
        .find_map(|l| {
            let rest = l.trim().strip_prefix("#define IPOPT_VERSION ")?;
            Some(rest.trim().trim_matches('"').to_string())
        })
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=DMOC_IPOPT_VERSION={version}");
}
