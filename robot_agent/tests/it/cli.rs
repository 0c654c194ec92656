//! The `robot_agent` binary as a user runs it.

use std::path::PathBuf;
use std::process::Command;

use robot_agent::RoomAwarenessParams;

fn agent() -> Command {
    Command::new(env!("CARGO_BIN_EXE_robot_agent"))
}

#[test]
fn help_explains_each_command_with_an_example() {
    let out = agent().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("evaluate-images") && text.contains("print-config"),
        "{text}"
    );
    let out = agent().args(["evaluate-images", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("Example: robot_agent evaluate-images"));
}

#[test]
fn print_config_prints_the_defaults_as_toml_that_loads_back() {
    let out = agent().arg("print-config").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        RoomAwarenessParams::from_toml(&text, "printed").unwrap(),
        RoomAwarenessParams::default()
    );
}

#[test]
fn a_bad_config_file_or_folder_is_a_clear_error_with_exit_code_two() {
    let dir = std::env::temp_dir().join(format!("ra-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("robot5.toml");
    std::fs::write(&cfg, "[tiles]\ncolums = 36\n").unwrap();
    let out = agent()
        .arg("--config")
        .arg(&cfg)
        .arg("print-config")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("robot5.toml") && err.contains("colums"), "{err}");
    let out = agent()
        .args(["evaluate-images", "/nonexistent/physar"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a folder"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn evaluate_images_prints_a_line_per_image_and_the_count_last() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/physar");
    if !data.is_dir() {
        eprintln!("skipped: {} is absent", data.display());
        return;
    }
    let out = agent().arg("evaluate-images").arg(&data).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 10 + 2, "{text}");
    assert!(lines[lines.len() - 2].starts_with("smallest margin "));
    assert_eq!(*lines.last().unwrap(), "correct 10/10");
    assert!(out.status.success());
}

#[test]
fn replay_of_a_file_that_is_not_a_recording_says_which_file_and_exits_with_two() {
    let path = std::env::temp_dir().join(format!("ra-cli-not-mcap-{}.mcap", std::process::id()));
    std::fs::write(&path, b"not an mcap file at all").unwrap();
    let out = agent().arg("replay").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not-mcap") && err.contains("MCAP"), "{err}");
    std::fs::remove_file(path).ok();
}

#[test]
fn config_files_given_twice_are_layers_the_robots_over_the_venues() {
    let dir = std::env::temp_dir().join(format!("ra-cli-layers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let venue = dir.join("venue.toml");
    let robot = dir.join("robot2.toml");
    std::fs::write(&venue, "[controller]\nhold_s = 0.8\ncooldown_s = 4.0\n").unwrap();
    std::fs::write(&robot, "[controller]\nhold_s = 0.6\n").unwrap();
    let out = agent()
        .arg("--config")
        .arg(&venue)
        .arg("--config")
        .arg(&robot)
        .arg("print-config")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p = RoomAwarenessParams::from_toml(&String::from_utf8_lossy(&out.stdout), "printed").unwrap();
    assert_eq!((p.controller.hold_s, p.controller.cooldown_s), (0.6, 4.0));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_shipped_service_file_starts_the_agent_with_flags_and_values_it_accepts() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let service = std::fs::read_to_string(root.join("deploy/robot_agent.service")).unwrap();
    let env = std::fs::read_to_string(root.join("deploy/robot_agent.env")).unwrap();
    let vars: Vec<(String, String)> = env
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (format!("${{{k}}}"), v.to_string()))
        .collect();
    let exec = service
        .lines()
        .find_map(|l| l.strip_prefix("ExecStart="))
        .expect("an ExecStart line");
    let args: Vec<String> = exec
        .split_whitespace()
        .skip(1)
        .map(|a| {
            let mut a = a.replace("%h", "/home/nao");
            for (k, v) in &vars {
                a = a.replace(k, v);
            }
            a
        })
        .collect();
    assert!(
        !args.iter().any(|a| a.contains('$') || a.contains('%')),
        "{args:?}"
    );
    // Every flag and value is parsed before --help answers.
    let out = agent().args(&args).arg("--help").output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("--robot-listen"));
}
