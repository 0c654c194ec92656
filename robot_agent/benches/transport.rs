//! What the agent costs per camera frame when the robot's software is another
//! process, against what the room awareness itself costs, side by side in one
//! run: 640×480 YUYV frames at 30 Hz from this process (as the robot's
//! software) to a robot agent in a child process over its own link
//! (`--robot-listen`, Zenoh on loopback TCP), each answered before the next;
//! the child's CPU time (user + system, from `/proc`) per frame, against the
//! time of `RoomAwareness::update` on the same frame in this process, and of
//! the agent's logic in this process (the sealed frame opened and decoded, then
//! `Agent::input`), as a robot framework that links the library pays.
//!
//! Run: `cargo bench -p robot_agent --bench transport [-- --frames 450]`
//! (uses the HTWK NAO frame of `../shared/data` when it is there, else a
//! synthetic one).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::time::{Duration, Instant};

use protocol::auth::{wall_ms, Sealer};
use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Mode, NetworkArgs};
use protocol::{Body, FrameInputMsg, Pose};
use robot_agent::camera::HeadAngles;
use robot_agent::frames::RobotPose;
use robot_agent::node::AgentConfig;
use robot_agent::yuyv::{YuyvBuffer, YuyvImage};
use robot_agent::{FrameInput, RoomAwareness, RoomAwarenessParams};

const TEAM: u8 = 5;
const PLAYER: u8 = 2;
const CHILD: &str = "RA_TRANSPORT_AGENT_ENDPOINT";

fn frame() -> YuyvBuffer {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/htwk/image.yuv422");
    robot_agent::image_files::load_yuyv_file(&path, 640, 480).unwrap_or_else(|_| {
        eprintln!("(no {}: a synthetic frame)", path.display());
        let mut data = Vec::with_capacity(640 * 480 * 2);
        for i in 0..640 * 480 {
            let band = ((i % 640) / 80) as u8;
            data.extend_from_slice(&[
                40 + 25 * band,
                60 + 30 * (band % 3),
                40 + 25 * band,
                200 - 20 * band,
            ]);
        }
        data.truncate(640 * 480 * 2);
        YuyvBuffer {
            width: 640,
            height: 480,
            data,
        }
    })
}

const POSE: (f64, f64, f64) = (-3.0, -2.0, 0.6);

/// Frame `k` as the robot's software sends it.
fn frame_msg(image: &YuyvBuffer, k: usize) -> FrameInputMsg {
    FrameInputMsg {
        localization_reset: k == 0,
        ..FrameInputMsg::standing(
            k as u64,
            image.width,
            image.height,
            image.data.clone(),
            Pose {
                x: POSE.0 as f32,
                y: POSE.1 as f32,
                theta: POSE.2 as f32,
            },
            0.05,
        )
    }
}

/// CPU time of a process so far, seconds (utime + stime of `/proc/PID/stat`).
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // The command name may hold spaces: fields count from after its ')'.
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    // USER_HZ, 100 on Linux.
    ticks / 100.0
}

/// The child: a robot agent whose robot link listens on `endpoint`, its team
/// link a session connected nowhere; until its standard input closes.
fn agent_child(endpoint: &str) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let robot = zenoh::open(
            NetworkArgs::loopback(Mode::Peer, Some(endpoint.to_string()), None)
                .config(Mode::Peer)
                .unwrap(),
        )
        .await
        .unwrap();
        let team = zenoh::open(
            NetworkArgs::loopback(Mode::Peer, None, None)
                .config(Mode::Peer)
                .unwrap(),
        )
        .await
        .unwrap();
        let config = AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default());
        let stdin_closed = async {
            let _ = tokio::task::spawn_blocking(|| {
                let mut s = String::new();
                let _ = std::io::stdin().read_line(&mut s);
            })
            .await;
        };
        let _ = robot_agent::node::run_with_robot_link(team, robot, config, stdin_closed).await;
    });
}

fn main() {
    if let Ok(endpoint) = std::env::var(CHILD) {
        agent_child(&endpoint);
        return;
    }
    let args: Vec<String> = std::env::args().collect();
    let frames: usize = args
        .iter()
        .position(|a| a == "--frames")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(450);
    let image = frame();

    // The room awareness alone, in this process, on the same frames.
    let mut ra = RoomAwareness::new(&RoomAwarenessParams::default());
    let view = YuyvImage::new(image.width, image.height, &image.data).unwrap();
    let pose = RobotPose::new(POSE.0, POSE.1, POSE.2);
    let head = HeadAngles {
        yaw: 0.0,
        pitch: 0.05,
    };
    let mut update = Duration::ZERO;
    for k in 0..frames {
        let input = FrameInput::new(k as f64 / 30.0, view, pose, head);
        let start = Instant::now();
        let _ = std::hint::black_box(ra.update(&input));
        if k >= 30 {
            update += start.elapsed();
        }
    }
    let update_ms = update.as_secs_f64() * 1e3 / (frames - 30) as f64;

    // The agent in this process: the sealed frame's bytes opened and decoded
    // as the node does, then `Agent::input` (what a robot framework that runs
    // the agent's logic in its own process pays, without any transport).
    let key = keys::robot(TEAM, PLAYER, RobotTopic::Input);
    let mut agent =
        robot_agent::agent::Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
    let mut opener = protocol::auth::Opener::insecure(TEAM, protocol::auth::DEFAULT_MAX_SKEW_MS);
    let mut in_process_sealer = Sealer::insecure(TEAM, PLAYER);
    let mut in_process = Duration::ZERO;
    for k in 0..frames {
        let bytes = in_process_sealer
            .seal(
                &key,
                (k as u64) * 33,
                wall_ms(),
                Body::FrameInput(frame_msg(&image, k)),
            )
            .unwrap();
        let start = Instant::now();
        if let Ok(protocol::auth::Opened {
            envelope:
                protocol::Envelope {
                    body: Body::FrameInput(msg),
                    time_ms,
                    ..
                },
            ..
        }) = opener.open(&key, PLAYER, &bytes, wall_ms())
        {
            let _ = std::hint::black_box(agent.handle(robot_agent::agent::Event::Frame {
                msg,
                time_ms,
                wall_ms: time_ms,
            }));
        }
        if k >= 30 {
            in_process += start.elapsed();
        }
    }
    let in_process_ms = in_process.as_secs_f64() * 1e3 / (frames - 30) as f64;

    // The agent in a child process, fed as the robot's software feeds it.
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().unwrap());
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .env(CHILD, &endpoint)
        .stdin(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    let (cpu, wall) = runtime.block_on(async {
        tokio::time::sleep(Duration::from_millis(500)).await;
        let software = zenoh::open(
            NetworkArgs::loopback(Mode::Client, None, Some(endpoint.clone()))
                .config(Mode::Client)
                .unwrap(),
        )
        .await
        .unwrap();
        let outputs = software
            .declare_subscriber(keys::robot(TEAM, PLAYER, RobotTopic::Output))
            .await
            .unwrap();
        let key = keys::robot(TEAM, PLAYER, RobotTopic::Input);
        let mut sealer = Sealer::insecure(TEAM, PLAYER);
        let period = Duration::from_secs_f64(1.0 / 30.0);
        let mut cpu_from = 0.0;
        let mut wall_from = Instant::now();
        let mut next = Instant::now();
        for k in 0..frames {
            if k == 30 {
                cpu_from = cpu_s(pid);
                wall_from = Instant::now();
            }
            let msg = frame_msg(&image, k);
            let bytes = sealer
                .seal(&key, (k as u64) * 33, wall_ms(), Body::FrameInput(msg))
                .unwrap();
            software.put(&key, bytes).await.unwrap();
            // Its answer before the next frame.
            let _ = tokio::time::timeout(Duration::from_secs(5), outputs.recv_async()).await;
            next += period;
            tokio::time::sleep_until(next.into()).await;
        }
        let cpu = cpu_s(pid) - cpu_from;
        let wall = wall_from.elapsed().as_secs_f64();
        let _ = software.close().await;
        (cpu, wall)
    });
    // Its peak resident memory, before it stops.
    let peak_mib = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|k| k.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0);
    drop(child.stdin.take());
    let _ = child.wait();
    let n = (frames - 30) as f64;
    let agent_ms = cpu * 1e3 / n;
    println!(
        "640x480 frames at 30 Hz, {} measured: agent process {agent_ms:.3} ms of CPU per frame ({:.1} % of a core over {wall:.1} s, peak resident memory {peak_mib:.1} MiB); RoomAwareness::update in this process {update_ms:.3} ms; ratio {:.1}; the agent in this process (open, decode, Agent::handle) {in_process_ms:.3} ms, ratio {:.1}",
        frames - 30,
        100.0 * cpu / wall,
        agent_ms / update_ms,
        in_process_ms / update_ms
    );
}
