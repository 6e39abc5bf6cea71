//! The README's Library section is `examples/crane.rs` (from its first `use` line on), so the
//! code a reader copies is the code `scripts/downstream.sh` builds and runs.

#[test]
fn the_readme_library_section_is_the_crane_example() {
    let readme = include_str!("../README.md");
    let crane = include_str!("../examples/crane.rs");
    let section = &readme[readme.find("## Library\n").expect("a Library section")..];
    let start = section.find("```rust\n").expect("a rust block") + "```rust\n".len();
    let block = &section[start..start + section[start..].find("```").expect("closed block")];
    let code = &crane[crane.find("use dmoc::").expect("use lines")..];
    assert_eq!(
        block, code,
        "README.md's Library block differs from examples/crane.rs"
    );
}
