//! The `sim_team` binary.

use std::process::Command;

fn sim_team(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sim_team"))
        .args(args)
        .output()
        .expect("sim_team runs")
}

#[test]
fn paper_prints_a_json_row_per_mode_and_test() {
    let out = sim_team(&[
        "paper",
        "--trials",
        "1",
        "--walking-trials",
        "0",
        "--width",
        "96",
        "--height",
        "72",
        "--mode",
        "sl-only",
        "--mode",
        "solo",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let rows = rows.as_array().expect("an array");
    assert_eq!(rows.len(), 2);
    for key in [
        "mode",
        "test",
        "trials",
        "correct",
        "flip",
        "purge",
        "failed",
        "wrong_signals",
        "median_s",
        "p95_s",
        "mean_signal_s",
    ] {
        assert!(rows[0].get(key).is_some(), "no {key} in {}", rows[0]);
    }
    assert_eq!(rows[0]["mode"], "sl-only");
    assert_eq!(rows[0]["correct"], 0);
    // The table goes to stderr.
    assert!(String::from_utf8_lossy(&out.stderr).contains("median s"));
}

#[test]
fn a_missing_venue_file_is_a_clear_error_with_exit_code_two() {
    let out = sim_team(&["game", "--venue", "no/such/venue.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/venue.toml"), "{err}");
}

#[test]
fn every_command_explains_itself_with_an_example() {
    for cmd in ["paper", "game", "render"] {
        let out = sim_team(&[cmd, "--help"]);
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Example:"), "{cmd}");
    }
}

#[test]
fn a_pace_that_is_not_a_positive_factor_is_refused_before_anything_runs() {
    for command in ["scenario", "game"] {
        for pace in ["0", "-1", "NaN", "inf"] {
            let out = sim_team(&[command, "--pace", pace]);
            assert_eq!(out.status.code(), Some(2), "{command} --pace {pace}");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("--pace"), "{command} --pace {pace}: {err}");
        }
    }
    // A game paced without agents to pace is refused too.
    let out = sim_team(&["game", "--mode", "sl-only", "--pace", "2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not sl-only"));
}

#[test]
fn a_configuration_layer_for_the_simulated_robots_with_an_unknown_field_is_refused_naming_it() {
    let dir = std::env::temp_dir().join(format!("sim-team-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("robot2.toml");
    std::fs::write(&cfg, "[controller]\nhold = 1.0\n").unwrap();
    for command in ["game", "paper", "scenario"] {
        let out = sim_team(&[command, "--config", cfg.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{command}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("robot2.toml") && err.contains("hold"),
            "{command}: {err}"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn challenge_shards_merged_by_merge_results_give_the_table_of_the_single_run() {
    let args = [
        "challenge",
        "--condition",
        "heads-on-ball",
        "--mode",
        "sl-only",
        "--trials",
        "3",
        "--limit-s",
        "5",
        "--json",
    ];
    let run = |extra: &[&str]| {
        let out = sim_team(&[&args[..], extra].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    };
    let whole = run(&[]);
    let dir = std::env::temp_dir().join(format!("sim_team_shards_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let mut files = Vec::new();
    for shard in ["1/2", "2/2"] {
        let path = dir.join(format!("part{}.json", &shard[..1]));
        std::fs::write(&path, run(&["--shard", shard])).expect("a part");
        files.push(path.display().to_string());
    }
    let rows: serde_json::Value = serde_json::from_slice(&whole).expect("JSON");
    let row = &rows[0];
    assert_eq!(
        (row["condition"].as_str(), row["mode"].as_str()),
        (Some("heads-on-ball"), Some("sl-only"))
    );
    assert_eq!(row["trials"], 3);
    assert!(row["robot_hours"].as_f64().is_some_and(|h| h > 0.0), "{row}");
    let part: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&files[1]).expect("part 2")).expect("JSON");
    assert_eq!(part[0]["trials"], 1, "shard 2/2 of 3 trials has trial 1 alone");

    let merged = sim_team(&["merge-results", &files[0], &files[1]]);
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    let merged: serde_json::Value = serde_json::from_slice(&merged.stdout).expect("JSON");
    assert_eq!(merged, rows, "the shards merged are the single run");

    let one = sim_team(&["merge-results", &files[0]]);
    assert!(!one.status.success());
    let err = String::from_utf8_lossy(&one.stderr);
    assert!(err.contains("missing [1]"), "{err}");

    // The run against itself, trial against trial: nothing moved.
    let whole_path = dir.join("whole.json");
    std::fs::write(&whole_path, &whole).expect("the whole run");
    let whole_path = whole_path.display().to_string();
    let same = sim_team(&["compare-results", &whole_path, &whole_path, "--json"]);
    assert!(same.status.success(), "{}", String::from_utf8_lossy(&same.stderr));
    let same: serde_json::Value = serde_json::from_slice(&same.stdout).expect("JSON");
    let row = &same["rows"][0];
    assert_eq!(row["row"], "heads-on-ball sl-only");
    assert_eq!(
        (row["trials"].as_u64(), row["time_p"].as_f64()),
        (Some(3), Some(1.0))
    );
    assert_eq!(row["changed"].as_array().map(Vec::len), Some(0));
    // A shard is not the whole run: refused, naming both files.
    let part = sim_team(&["compare-results", &whole_path, &files[0]]);
    assert!(!part.status.success());
    let err = String::from_utf8_lossy(&part.stderr);
    assert!(
        err.contains(&whole_path) && err.contains(&files[0]) && err.contains("merge the shards first"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn challenge_refuses_a_shard_beyond_its_count_and_merge_results_names_a_file_that_is_not_its_json() {
    let out = sim_team(&["challenge", "--shard", "3/2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected I/N"));
    let path = std::env::temp_dir().join(format!("sim_team_not_rows_{}.json", std::process::id()));
    std::fs::write(&path, "{\"rows\": 1}").expect("a file");
    let out = sim_team(&["merge-results", &path.display().to_string()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&path.display().to_string()) && err.contains("sim_team challenge --json"),
        "{err}"
    );
    let _ = std::fs::remove_file(&path);
}
