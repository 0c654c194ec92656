//! Workspace-level checks: what the README promises, CI runs.

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The shell commands in the README's set-up section.
fn setup_commands() -> Vec<String> {
    let readme = read("README.md");
    let section = readme
        .split("## Set-up")
        .nth(1)
        .expect("README has a Set-up section");
    let section = section.split("\n## ").next().unwrap_or("");
    section
        .lines()
        .filter(|l| l.starts_with("cargo "))
        .map(|l| l.trim().to_string())
        .collect()
}

#[test]
fn the_readme_has_exactly_two_set_up_commands() {
    let cmds = setup_commands();
    assert_eq!(cmds.len(), 2, "{cmds:?}");
}

#[test]
fn ci_runs_the_readme_test_command_and_the_lints() {
    let cmds = setup_commands();
    let test = cmds
        .iter()
        .find(|c| c.starts_with("cargo test"))
        .expect("a test command");
    let ci = read(".ci/run");
    assert!(ci.contains(test.as_str()), "CI does not run `{test}`");
    assert!(ci.contains("cargo fmt --all -- --check"));
    assert!(ci.contains("-D warnings") && ci.contains("--all-targets"));
    assert!(test.contains("--locked"));
}
