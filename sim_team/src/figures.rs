//! The pictures of docs/how-it-works.md, like the paper's figures, from simulated trials
//! of the paper's protocol (`sim_team figures`): one robot learns the hall on
//! a loop through the middle of the field, correctly localised, then it is put
//! down beside the field with its self-localization set to the mirrored pose.
//!
//! * `confidence_head_only` (PNG, SVG): the confidences and commands of a
//!   head-only trial with this project's defaults (Fig. 5);
//! * `confidence_head_only_paper`: the same trial with the room awareness as
//!   published;
//! * `confidence_walking`: a walking trial (Fig. 6 c, d);
//! * `background_model`: the model learned in the head-only trial, the
//!   cylinder unrolled, with a sector's histograms (Fig. 3, Fig. 4 a);
//! * `top_view`: the field just after the mirroring, with the robot, its
//!   self-localization particles and its view-direction particles;
//! * `camera_tiles` (PNG): the robot's last camera image of the learning phase
//!   with the projected tiles, their histograms and the model's (Fig. 4 b).

use std::path::{Path, PathBuf};

use anyhow::Context;
use robot_agent::controller::Command;
use robot_agent::pictures::{
    save, CameraOverlay, ConfidenceHistory, ConfidenceSample, ModelPicture, TopRobot, TopView,
};
use robot_agent::yuyv::ycbcr_to_rgb;
use robot_agent::RoomAwarenessParams;

use crate::experiment::{mirror_robot, single_robot_world, Test};
use crate::field::{dims, line_segments};
use crate::venue::Venue;
use crate::world::{Awareness, EventKind, World, WorldParams};

/// Settings of the figures' trials.
#[derive(Clone, Debug)]
pub struct FigureSettings {
    /// Learning before the mirroring, and how long a trial goes on after it,
    /// seconds.
    pub learn_s: f64,
    pub after_s: f64,
    pub after_walking_s: f64,
    /// Seconds of the learning phase shown before the mirroring.
    pub shown_before_s: f64,
    pub world: WorldParams,
}

impl Default for FigureSettings {
    fn default() -> Self {
        Self {
            learn_s: 60.0,
            after_s: 15.0,
            after_walking_s: 40.0,
            shown_before_s: 5.0,
            world: WorldParams::default(),
        }
    }
}

/// What a trial recorded for the pictures.
struct Recording {
    samples: Vec<ConfidenceSample>,
    commands: Vec<(f64, Command)>,
    mirrored_spans: Vec<(f64, f64)>,
}

/// Runs one trial of the paper's protocol, calling `at_mirroring` with the world
/// at the end of learning and `after_mirroring` two ticks after the mirroring.
fn trial(
    test: Test,
    params: &RoomAwarenessParams,
    settings: &FigureSettings,
    venue: &Venue,
    at_learned: &mut dyn FnMut(&World) -> anyhow::Result<()>,
    after_mirroring: &mut dyn FnMut(&World) -> anyhow::Result<()>,
) -> anyhow::Result<Recording> {
    let (mut world, start) = single_robot_world(
        &settings.world,
        venue,
        0,
        2,
        Awareness::Local(Box::new(params.clone())),
    );
    let rate = world.params().rate_hz;
    let learn_steps = (settings.learn_s * rate).round() as u64;
    let t_mirror = learn_steps as f64 / rate;
    let mut rec = Recording {
        samples: Vec::new(),
        commands: Vec::new(),
        mirrored_spans: Vec::new(),
    };
    let mut mirrored_since: Option<f64> = None;
    let mut record = |world: &mut World, rec: &mut Recording| {
        let t = world.time() - t_mirror;
        for e in world.drain_events() {
            if let EventKind::Command { command, .. } = e.kind {
                rec.commands.push((e.time - t_mirror, command));
            }
        }
        let Some(r) = world.robots().first() else { return };
        if let Some([current, mirrored]) = r.confidences {
            if t >= -settings.shown_before_s {
                rec.samples.push(ConfidenceSample {
                    time: t,
                    current,
                    mirrored,
                });
            }
        }
        match (r.is_mirrored(), mirrored_since) {
            (true, None) => mirrored_since = Some(t),
            (false, Some(from)) => {
                rec.mirrored_spans.push((from, t));
                mirrored_since = None;
            }
            _ => {}
        }
    };
    for _ in 0..learn_steps {
        world.step();
        record(&mut world, &mut rec);
    }
    at_learned(&world)?;
    mirror_robot(&mut world, test, start);
    let after = if test == Test::Walking {
        settings.after_walking_s
    } else {
        settings.after_s
    };
    let steps = (after * rate).round() as u64;
    for k in 0..steps {
        world.step();
        record(&mut world, &mut rec);
        if k == 1 {
            after_mirroring(&world)?;
        }
    }
    if let Some(from) = mirrored_since {
        rec.mirrored_spans.push((from, world.time() - t_mirror));
    }
    Ok(rec)
}

fn history(rec: &Recording, title: &str, stem: &Path, written: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let picture = ConfidenceHistory {
        title,
        samples: &rec.samples,
        commands: &rec.commands,
        mirrored_spans: &rec.mirrored_spans,
    };
    written.extend(save(&picture, stem, true)?);
    Ok(())
}

/// The `n` neighbouring columns the model knows best.
fn best_sector(model: &robot_agent::model::BackgroundModel, n: u16) -> u16 {
    let g = model.geometry();
    let column_count = |c: u16| -> u64 {
        (0..g.rows)
            .map(|row| u64::from(model.tile(g.id(row, c % g.columns)).count.min(1000)))
            .sum()
    };
    (0..g.columns)
        .max_by_key(|&first| (0..n).map(|k| column_count(first + k)).sum::<u64>())
        .unwrap_or(0)
}

/// Writes every picture into `out` (created if missing); the files written.
pub fn write_figures(out: &Path, venue: &Venue, settings: &FigureSettings) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut written = Vec::new();
    let ours = RoomAwarenessParams::default();
    let mut from_learning = Vec::new();
    let mut from_mirroring = Vec::new();
    let mut learned = |world: &World| -> anyhow::Result<()> {
        let Some(ra) = world.robots().first().and_then(|r| r.awareness.as_ref()) else {
            anyhow::bail!("the robot has no room awareness");
        };
        let model = ra.model();
        let histogram = &ra.params().histogram;
        let picture = ModelPicture {
            title: &format!(
                "Background model after {:.0} s of learning beside the field ({} of {} tiles known)",
                settings.learn_s,
                model.known_tiles(),
                model.geometry().count()
            ),
            model,
            histogram,
            sector: (best_sector(model, 6), 6),
        };
        from_learning.extend(save(&picture, &out.join("background_model"), true)?);
        let image = world.last_image();
        let overlay = CameraOverlay {
            rgb: &image.to_rgb(),
            width: image.width,
            height: image.height,
            views: ra.extractor().views(),
            percepts: ra.extractor().percepts(),
            histogram,
            model: Some(model),
            caption: "yellow: tiles used, bars: perceived histogram, black ticks: the model's mean".into(),
        };
        let path = out.join("camera_tiles.png");
        overlay.save_png(&path)?;
        from_learning.push(path);
        Ok(())
    };
    let mut top = |world: &World| -> anyhow::Result<()> {
        let Some(r) = world.robots().first() else {
            return Ok(());
        };
        let Some(ra) = r.awareness.as_ref() else {
            return Ok(());
        };
        let particles: Vec<(f64, f64, f64)> = r.localization.particles().collect();
        let view: Vec<(f64, f64)> = ra
            .filter()
            .azimuths()
            .iter()
            .copied()
            .zip(ra.filter().weights().iter().copied())
            .collect();
        let lines = line_segments();
        let robots = [TopRobot {
            truth: r.truth,
            estimate: r.estimate(),
            colour: ycbcr_to_rgb([76, 85, 255]),
            label: "robot 1".into(),
        }];
        let picture = TopView {
            title: "Just after the mirroring: the robot believes it stands on the other side",
            lines: &lines,
            circles: &[([0.0, 0.0], dims::CENTRE_CIRCLE_RADIUS)],
            carpet: [dims::CARPET_HALF_LENGTH, dims::CARPET_HALF_WIDTH],
            radius: ra.params().tiles.radius,
            robots: &robots,
            particles: &particles,
            view_particles: &view,
        };
        from_mirroring.extend(save(&picture, &out.join("top_view"), true)?);
        Ok(())
    };
    let rec = trial(Test::HeadOnly, &ours, settings, venue, &mut learned, &mut top)?;
    written.append(&mut from_learning);
    written.append(&mut from_mirroring);
    history(
        &rec,
        "Head-only trial, this project's defaults: mirrored at t = 0",
        &out.join("confidence_head_only"),
        &mut written,
    )?;
    let paper = RoomAwarenessParams::paper()?;
    for (test, params, title, stem) in [
        (
            Test::HeadOnly,
            &paper,
            "Head-only trial, the room awareness as published: mirrored at t = 0",
            "confidence_head_only_paper",
        ),
        (
            Test::Walking,
            &ours,
            "Walking trial (penalty mark to penalty mark and back), this project's defaults",
            "confidence_walking",
        ),
    ] {
        let rec = trial(test, params, settings, venue, &mut |_| Ok(()), &mut |_| Ok(()))?;
        history(&rec, title, &out.join(stem), &mut written)?;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figures_command_writes_every_picture_of_how_it_works() {
        let settings = FigureSettings {
            learn_s: 4.0,
            after_s: 2.0,
            after_walking_s: 2.0,
            shown_before_s: 1.0,
            world: WorldParams {
                width: 160,
                height: 120,
                ..WorldParams::default()
            },
        };
        let out = std::env::temp_dir().join(format!("sim-figures-{}", std::process::id()));
        let written = write_figures(&out, &Venue::procedural(2), &settings).unwrap();
        let names: Vec<String> = written
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        for expected in [
            "background_model.png",
            "background_model.svg",
            "camera_tiles.png",
            "top_view.png",
            "top_view.svg",
            "confidence_head_only.png",
            "confidence_head_only.svg",
            "confidence_head_only_paper.png",
            "confidence_walking.png",
        ] {
            assert!(
                names.iter().any(|n| n == expected),
                "{expected} missing from {names:?}"
            );
        }
        for p in &written {
            assert!(
                std::fs::metadata(p).unwrap().len() > 1000,
                "{} is empty",
                p.display()
            );
        }
        std::fs::remove_dir_all(out).ok();
    }
}
