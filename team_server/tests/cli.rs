//! The `team_server` binary as a user meets it (this test also makes `cargo
//! test --workspace` build the binary the workspace's end-to-end tests run).

use std::process::Command;

fn team_server() -> Command {
    Command::new(env!("CARGO_BIN_EXE_team_server"))
}

#[test]
fn help_explains_the_identity_and_the_credentials_it_takes() {
    let out = team_server().arg("--help").output().expect("team_server runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for word in ["--identity", "--model", "--gamecontroller", "init-team"] {
        assert!(text.contains(word), "--help says nothing of {word}:\n{text}");
    }
}

#[test]
fn init_team_writes_a_folder_per_machine_and_never_overwrites_one() {
    let dir = std::env::temp_dir().join(format!("team_server_cli_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let issue = || {
        team_server()
            .args(["init-team", "--team", "5", "--players", "1-2"])
            .arg(&dir)
            .output()
            .expect("team_server runs")
    };
    let first = issue();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    for folder in ["server", "robot1", "robot2", "authority"] {
        assert!(dir.join(folder).is_dir(), "no {folder}/");
    }
    let again = issue();
    assert!(
        !again.status.success(),
        "a second init-team overwrote the credentials"
    );
    assert!(!String::from_utf8_lossy(&again.stderr).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_configuration_file_with_an_unknown_field_stops_the_server_before_it_listens() {
    let dir = std::env::temp_dir().join(format!("team_server_cfg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("server.toml");
    std::fs::write(&cfg, "[tiles]\ncolums = 36\n").unwrap();
    let out = team_server()
        .arg("--config")
        .arg(&cfg)
        .output()
        .expect("team_server runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("server.toml") && err.contains("colums"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
