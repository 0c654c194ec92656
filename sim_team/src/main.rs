//! `sim_team`: the simulated SPL team. For now it renders what a robot's top camera
//! sees in the procedural hall.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::image::YuyvBuffer;
use sim_team::render::{Effects, Renderer};
use sim_team::venue::Venue;

/// Simulated SPL field in a room.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Renders one robot's top-camera image of the procedural hall as a PNG.
    ///
    /// Example: sim_team render --x -3 --y -2 --heading-deg 30 --out view.png
    Render {
        /// Robot position on the field, metres.
        #[arg(long, default_value_t = -3.0, allow_hyphen_values = true)]
        x: f64,
        #[arg(long, default_value_t = -2.0, allow_hyphen_values = true)]
        y: f64,
        /// Robot heading, degrees counter-clockwise from +x.
        #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
        heading_deg: f64,
        /// Head yaw and pitch, degrees (pitch > 0 looks down).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        yaw_deg: f64,
        #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
        pitch_deg: f64,
        /// Seed of the procedural hall.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 640)]
        width: u32,
        #[arg(long, default_value_t = 480)]
        height: u32,
        /// Output PNG file.
        #[arg(long, default_value = "view.png")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    robot_agent::logging::init_tracing();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Render {
            x,
            y,
            heading_deg,
            yaw_deg,
            pitch_deg,
            seed,
            width,
            height,
            out,
        } => {
            if width == 0 || height == 0 || width % 2 != 0 || width > 4096 || height > 4096 {
                anyhow::bail!("image size {width}x{height}: width must be even and both in 1..=4096");
            }
            let params = CameraParams::default();
            let mut renderer = Renderer::new(Intrinsics::from_params(&params).scaled_to(width, height));
            let pose = RobotPose::new(x, y, heading_deg.to_radians());
            let head = HeadAngles {
                yaw: yaw_deg.to_radians(),
                pitch: pitch_deg.to_radians(),
            };
            let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
            let mut img = YuyvBuffer::filled(width, height, [0, 128, 128])?;
            renderer.render(&Venue::procedural(seed), &cam, &[], &Effects::default(), &mut img);
            robot_agent::io::save_png(&out, width, height, img.to_rgb())?;
            println!("wrote {}", out.display());
            Ok(())
        }
    }
}
