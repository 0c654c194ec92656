//! Workspace-level checks: what the README promises, CI runs.

use std::path::PathBuf;

use system_tests::binary;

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

/// A child process that is interrupted (as by Ctrl-C) and reaped when dropped.
struct Process {
    name: String,
    child: std::process::Child,
    log: PathBuf,
}

impl Process {
    fn start(name: &str, bin: &str, args: &[&str], dir: &std::path::Path) -> Self {
        let log = dir.join(format!("{name}.log"));
        let out = std::fs::File::create(&log).expect("log file");
        let child = std::process::Command::new(binary(bin))
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdout(out.try_clone().expect("log file"))
            .stderr(out)
            .spawn()
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        Self {
            name: name.to_string(),
            child,
            log,
        }
    }

    /// Interrupts it and waits for it to end; its exit status and its output.
    fn interrupt(mut self) -> (std::process::ExitStatus, String) {
        let _ = std::process::Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let status = wait(&mut self.child, std::time::Duration::from_secs(30))
            .unwrap_or_else(|| panic!("{} did not stop on SIGINT", self.name));
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        (status, log)
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn wait(child: &mut std::process::Child, limit: std::time::Duration) -> Option<std::process::ExitStatus> {
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    None
}

#[test]
fn the_real_binaries_as_processes_run_the_fallen_robot_scenario_and_stop_cleanly_on_ctrl_c() {
    let dir = std::env::temp_dir().join(format!("room_awareness_e2e_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port();
    // The competition set-up of the README: the team's credentials, the server
    // on TLS with its identity, every agent with its own.
    let creds = dir.join("creds");
    let issued = std::process::Command::new(binary("team_server"))
        .args(["init-team", "--team", "7", "--players", "1-5"])
        .arg(&creds)
        .output()
        .expect("team_server init-team runs");
    assert!(
        issued.status.success(),
        "{}",
        String::from_utf8_lossy(&issued.stderr)
    );
    let folder = |name: &str| creds.join(name).display().to_string();
    let listen = format!("tls/127.0.0.1:{port}");
    let endpoint = format!("tls/localhost:{port}");
    let server_identity = folder("server");
    let server = Process::start(
        "team_server",
        "team_server",
        &[
            "--team",
            "7",
            "--identity",
            &server_identity,
            "--listen",
            &listen,
            "--publish-s",
            "0.1",
        ],
        &dir,
    );
    // The simulator is the GameController too: status packets to its base port,
    // control data to base + player.
    let gc_base = protocol::net::free_loopback_udp_port().expect("a free UDP port");
    let gc_base_arg = gc_base.to_string();
    let agents: Vec<Process> = (1..=5)
        .map(|p| {
            let player = p.to_string();
            let identity = folder(&format!("robot{p}"));
            let gc = format!("127.0.0.1:{}", gc_base + p);
            Process::start(
                &format!("robot_agent_{p}"),
                "robot_agent",
                &[
                    "run",
                    "--team",
                    "7",
                    "--player",
                    &player,
                    "--identity",
                    &identity,
                    "--mode",
                    "client",
                    "--connect",
                    &endpoint,
                    "--model-s",
                    "0.5",
                    "--gamecontroller",
                    &gc,
                    "--gamecontroller-return-port",
                    &gc_base_arg,
                ],
                &dir,
            )
        })
        .collect();
    // The simulator drives the five agents over the server's router.
    let sim_log = dir.join("sim_team.json");
    let mut sim = std::process::Command::new(binary("sim_team"))
        .args([
            "scenario",
            "fallen",
            "--trials",
            "1",
            "--team",
            "7",
            "--team-credentials",
            &creds.display().to_string(),
            "--connect",
            &endpoint,
            "--gamecontroller-base-port",
            &gc_base_arg,
            "--warm-up-s",
            "10",
            "--limit-s",
            "15",
            "--json",
        ])
        .stdout(std::fs::File::create(&sim_log).expect("sim output"))
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("sim_team starts");
    let status = wait(&mut sim, std::time::Duration::from_secs(600));
    if status.is_none() {
        let _ = sim.kill();
    }
    let status = status.expect("the scenario ends within 10 minutes");
    assert!(status.success(), "sim_team failed: {status}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sim_log).expect("sim output"))
            .expect("JSON on stdout");
    let fallen = &summary[0];
    assert_eq!(fallen["scenario"], "fallen", "{summary}");
    assert_eq!(fallen["trials"], 1, "{summary}");
    assert_eq!(
        fallen["correct"], 1,
        "the fallen robot did not find its heading: {summary}"
    );
    assert_eq!(fallen["wrong_flips"], 0, "{summary}");

    // Ctrl-C: every process says what it counted and exits successfully.
    for agent in agents {
        let name = agent.name.clone();
        let (status, log) = agent.interrupt();
        assert!(status.success(), "{name}: {status}\n{log}");
        let frames = log
            .split("frames: ")
            .nth(1)
            .and_then(|s| s.split(',').next())
            .and_then(|n| n.trim().parse::<u64>().ok())
            .unwrap_or_else(|| panic!("{name} printed no counters:\n{log}"));
        assert!(frames > 100, "{name} saw {frames} frames");
        // It followed the simulated GameController and answered it.
        let gc = |counter: &str| {
            log.split(&format!("{counter}: "))
                .nth(1)
                .and_then(|s| s.split(',').next())
                .and_then(|n| n.trim().parse::<u64>().ok())
                .unwrap_or_else(|| panic!("{name} printed no {counter}:\n{log}"))
        };
        assert!(gc("gamecontroller_packets") > 10, "{name}:\n{log}");
        assert!(gc("gamecontroller_returns") > 5, "{name}:\n{log}");
        assert_eq!(gc("gamecontroller_ignored"), 0, "{name}:\n{log}");
    }
    let (status, log) = server.interrupt();
    assert!(status.success(), "team_server: {status}\n{log}");
    assert!(log.contains("contributions_accepted"), "{log}");
    // Every robot's messages passed the server's checks.
    let counter = |name: &str| {
        log.split(&format!("{name}: "))
            .last()
            .and_then(|s| s.split(',').next())
            .and_then(|n| n.trim().parse::<u64>().ok())
            .unwrap_or_else(|| panic!("no {name} in:\n{log}"))
    };
    assert!(counter("contributions_accepted") > 0, "{log}");
    assert_eq!(counter("dropped_unauthenticated"), 0, "{log}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_team_server_killed_mid_game_comes_back_with_its_model_file_while_the_robots_keep_working() {
    let dir = std::env::temp_dir().join(format!("room_awareness_kill_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let free = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free loopback port")
            .port()
    };
    let (sim_port, server_port) = (free(), free());
    let sim_endpoint = format!("tcp/127.0.0.1:{sim_port}");
    let server_endpoint = format!("tcp/127.0.0.1:{server_port}");
    let model = dir.join("venue.rawm");
    let model_arg = model.display().to_string();
    let server_args = [
        "--team",
        "7",
        "--listen",
        &server_endpoint,
        "--model",
        &model_arg,
        "--snapshot-s",
        "1",
        "--publish-s",
        "0.1",
    ];
    let mut first = Process::start("team_server_1", "team_server", &server_args, &dir);
    // Each agent talks to the robot's software (the simulator) directly and to the
    // sideline server on its own, as on a robot.
    let agents: Vec<Process> = (1..=5)
        .map(|p| {
            let player = p.to_string();
            Process::start(
                &format!("robot_agent_{p}"),
                "robot_agent",
                &[
                    "run",
                    "--team",
                    "7",
                    "--player",
                    &player,
                    "--connect",
                    &sim_endpoint,
                    "--connect",
                    &server_endpoint,
                    "--model-s",
                    "0.5",
                ],
                &dir,
            )
        })
        .collect();
    let sim_out = dir.join("sim_team.json");
    let mut sim = std::process::Command::new(binary("sim_team"))
        .args([
            "scenario",
            "fallen",
            "--trials",
            "1",
            "--team",
            "7",
            "--mode",
            "peer",
            "--listen",
            &sim_endpoint,
            "--warm-up-s",
            "30",
            "--limit-s",
            "15",
            // Paced, as on robots: the agents must still see frames (and so send
            // their models) for some wall seconds after the server comes back,
            // however fast this machine runs the world.
            "--pace",
            "2",
            "--json",
        ])
        .stdout(std::fs::File::create(&sim_out).expect("sim output"))
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("sim_team starts");

    // Once the server has written its model, it is killed (SIGKILL: no goodbye).
    let start = std::time::Instant::now();
    while !model.exists() {
        assert!(
            start.elapsed().as_secs() < 300,
            "the server never wrote its model"
        );
        assert!(
            sim.try_wait().expect("sim").is_none(),
            "the scenario ended before the kill"
        );
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    std::thread::sleep(std::time::Duration::from_millis(1500));
    first.child.kill().expect("SIGKILL");
    let _ = first.child.wait();
    let on_disk = robot_agent::model::BackgroundModel::load(&model)
        .expect("the file the killed server left loads")
        .known_tiles();
    assert!(on_disk > 0);
    std::thread::sleep(std::time::Duration::from_secs(2));
    let second = Process::start("team_server_2", "team_server", &server_args, &dir);

    // The robots kept working: the scenario ends as it should.
    let status = wait(&mut sim, std::time::Duration::from_secs(600));
    if status.is_none() {
        let _ = sim.kill();
    }
    assert!(status.expect("the scenario ends within 10 minutes").success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sim_out).expect("sim output")).expect("JSON");
    assert_eq!(summary[0]["correct"], 1, "{summary}");
    for agent in agents {
        let name = agent.name.clone();
        let (status, log) = agent.interrupt();
        assert!(status.success(), "{name}: {status}\n{log}");
    }
    let (status, log) = second.interrupt();
    assert!(status.success(), "{log}");
    // The restarted server loaded what the killed one had written, and the
    // agents, finding it back, sent it their models again.
    let loaded: usize = log
        .lines()
        .find(|l| l.contains("merged model loaded"))
        .and_then(|l| l.split("tiles=").nth(1))
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("the restarted server loaded no model:\n{log}"));
    assert_eq!(loaded, on_disk, "{log}");
    let accepted: u64 = log
        .split("contributions_accepted: ")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0);
    assert!(accepted > 0, "no agent came back to the restarted server:\n{log}");
    drop(first);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_gamecontroller_built_on_the_official_header_hears_a_running_agent_once_a_second() {
    use protocol::auth::{wall_ms, Sealer};
    use protocol::keys::{self, RobotTopic};
    use protocol::net::{free_loopback_port, free_loopback_udp_port, Mode, NetworkArgs};
    use protocol::{Body, FrameInputMsg, Pose};

    let reference = root().join("../shared/reference");
    if !reference.join("RoboCupGameControlData.h").exists() {
        eprintln!("skipped: {} is missing", reference.display());
        return;
    }
    let dir = std::env::temp_dir().join(format!("room_awareness_gc_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let program = dir.join("gamecontroller");
    let built = std::process::Command::new("cc")
        .args([
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-D_DEFAULT_SOURCE",
            "-I",
        ])
        .arg(&reference)
        .arg(root().join("tests/c/gamecontroller.c"))
        .arg("-o")
        .arg(&program)
        .output()
        .expect("cc runs (.ci/run installs it)");
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );

    let port = free_loopback_port().expect("a free port");
    let control = free_loopback_udp_port().expect("a free UDP port");
    let back = free_loopback_udp_port().expect("a free UDP port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let agent = Process::start(
        "agent",
        "robot_agent",
        &[
            "run",
            "--team",
            "5",
            "--player",
            "2",
            "--listen",
            &endpoint,
            "--gamecontroller",
            &format!("127.0.0.1:{control}"),
            "--gamecontroller-return-port",
            &back.to_string(),
        ],
        &dir,
    );
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("a runtime");
    let output = runtime.block_on(async {
        let t = std::time::Duration::from_secs(10);
        let config = NetworkArgs::loopback(Mode::Peer, None, Some(endpoint.clone()))
            .config(Mode::Peer)
            .expect("a Zenoh configuration");
        let session = tokio::time::timeout(t, zenoh::open(config))
            .await
            .expect("in time")
            .expect("a session");
        // The GameController for 6 s while the robot's software sends 10 frames a
        // second.
        let gc = std::process::Command::new(&program)
            .args([&control.to_string(), &back.to_string(), "5", "2", "6"])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("the GameController runs");
        let key = keys::robot(5, 2, RobotTopic::Input);
        let mut sealer = Sealer::insecure(5, 2);
        for k in 0..60u64 {
            let msg = FrameInputMsg {
                localization_reset: k == 0,
                ..FrameInputMsg::standing(
                    k,
                    64,
                    48,
                    [90u8, 128].repeat(64 * 48),
                    Pose {
                        x: -1.0,
                        y: 0.5,
                        theta: 0.25,
                    },
                    0.1,
                )
            };
            let bytes = sealer
                .seal(&key, k * 100, wall_ms(), Body::FrameInput(msg))
                .expect("a frame");
            let _ = tokio::time::timeout(t, session.put(&key, bytes)).await;
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        }
        let out = gc.wait_with_output().expect("the GameController ends");
        let _ = tokio::time::timeout(t, session.close()).await;
        out
    });
    let (status, log) = agent.interrupt();
    let line = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(output.status.success(), "{line}\nagent log:\n{log}");
    // About one status packet a second of the agent's frames (not one per team
    // status, five a second), each as the official structure has it.
    let valid: u32 = line
        .split("status packets: ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("a count");
    assert!((3..=7).contains(&valid), "{line}");
    assert!(line.contains(", 0 invalid"), "{line}");
    assert!(
        line.contains("player 2 team 5 fallen 0 pose -1000 500 0.25"),
        "{line}"
    );
    assert!(status.success(), "the agent did not stop cleanly: {log}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Python with the official `mcap` library, `zstandard`, `lz4` and
/// `jsonschema` (`.ci/run` makes it in `target/py`), or `RA_PYTHON`.
fn python_with_mcap() -> Option<PathBuf> {
    let python = std::env::var_os("RA_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target/py/bin/python"));
    let ok = std::process::Command::new(&python)
        .args(["-c", "import mcap, zstandard, lz4, jsonschema"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(python)
}

#[test]
fn the_official_python_mcap_library_reads_every_kind_of_recording_and_every_message_fits_its_schema() {
    use robot_agent::agent::{Agent, AgentConfig, Event};
    use robot_agent::params::RoomAwarenessParams;
    use robot_agent::record::{ChunkCompression, ImageFormat, RecordOptions, Recorder, TeamEvent};
    let Some(python) = python_with_mcap() else {
        eprintln!(
            "skipped: no Python with mcap, zstandard, lz4 and jsonschema in target/py or RA_PYTHON \
             (python3 -m venv target/py && target/py/bin/pip install mcap zstandard lz4 jsonschema)"
        );
        return;
    };
    let dir = std::env::temp_dir().join(format!("ra-python-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let kinds = [
        (ImageFormat::Jpeg, 1, ChunkCompression::Zstd),
        (ImageFormat::Raw, 3, ChunkCompression::Lz4),
        (ImageFormat::None, 1, ChunkCompression::None),
    ];
    let mut files = Vec::new();
    for (k, (images, image_every, compression)) in kinds.into_iter().enumerate() {
        let config = AgentConfig {
            record_options: RecordOptions {
                images,
                image_every,
                compression,
                ..RecordOptions::default()
            },
            ..AgentConfig::new(2, 3, RoomAwarenessParams::default())
        };
        let path = dir.join(format!("kind{k}.mcap"));
        let mut recorder = Recorder::create(&path, &config).unwrap();
        let mut agent = Agent::new(config);
        for tick in 0..20u64 {
            let (w, h) = (64u32, 48u32);
            let msg = protocol::FrameInputMsg {
                head_yaw: 0.1 * tick as f32,
                ..protocol::FrameInputMsg::standing(
                    tick + 1,
                    w,
                    h,
                    (0..w * h * 2).map(|i| (i as u64 * 3 + tick) as u8).collect(),
                    protocol::Pose {
                        x: -2.0,
                        y: 1.0,
                        theta: 0.5,
                    },
                    0.2,
                )
            };
            let time_ms = 1000 + 33 * tick;
            recorder.set_wall_clock(time_ms, 1_800_000_000_000 + time_ms);
            recorder.input(&msg, time_ms).unwrap();
            let effects = agent.handle(Event::Frame {
                msg,
                time_ms,
                wall_ms: 1_800_000_000_000 + time_ms,
            });
            if let Some(r) = robot_agent::agent::frame_result(&effects) {
                recorder
                    .result(&r, time_ms, agent.last_output(), agent.room_awareness())
                    .unwrap();
            }
            if tick == 5 {
                recorder.team_message(TeamEvent::ServerPresent, &[]).unwrap();
            }
        }
        recorder.finish(agent.room_awareness()).unwrap();
        files.push(path);
    }
    let out = std::process::Command::new(&python)
        .arg(root().join("tests/python/check_recording.py"))
        .args(&files)
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    assert!(
        lines[0].contains("chunks zstd") && lines[0].contains("foxglove.CompressedImage=20"),
        "{stdout}"
    );
    assert!(lines[0].contains("foxglove.ImageAnnotations=20"), "{stdout}");
    // Frames 0, 3, ..., 18 keep their image.
    assert!(
        lines[1].contains("chunks lz4") && lines[1].contains("foxglove.RawImage=7"),
        "{stdout}"
    );
    assert!(
        lines[2].contains("chunks none") && !lines[2].contains("Image"),
        "{stdout}"
    );
    for line in &lines {
        assert!(line.contains(" 0 faults"), "{stdout}");
    }
    std::fs::remove_dir_all(dir).ok();
}
