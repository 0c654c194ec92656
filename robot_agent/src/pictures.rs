//! Pictures like the paper's figures, drawn with `plotters` and written as PNG
//! (and SVG where a vector picture helps):
//!
//! * [`ConfidenceHistory`]: the confidence in the current and in the mirrored
//!   pose over time with the behaviour controller's commands marked (the
//!   paper's Fig. 5 and Fig. 6 c, d);
//! * [`ModelPicture`]: the background model around the field, the cylinder
//!   unrolled: every tile in its mean colour, and a sector of tiles with each
//!   histogram as bars and its spread (Fig. 3, Fig. 4 a);
//! * [`TopView`]: the field from above with the robots, a robot's
//!   self-localization particles and its view-direction particles on the
//!   cylinder;
//! * [`CameraOverlay`]: a camera image with the projected tiles and their
//!   histograms drawn on it (Fig. 4 b), PNG only.
//!
//! Text uses a font built into the program (Ubuntu Light, from
//! `epaint_default_fonts`), so pictures look the same on every machine.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Context};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::controller::Command;
use crate::frames::RobotPose;
use crate::histogram::{HistogramParams, Percept, BINS};
use crate::model::BackgroundModel;
use crate::tiles::TileView;
use crate::yuyv::ycbcr_to_rgb;

const FONT: &str = "sans-serif";

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_err()
        {
            tracing::warn!("the built-in font was refused; pictures get no text");
        }
    });
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e:?}")
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A picture that can be drawn on any `plotters` backend.
pub trait Picture {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Draws the picture into an RGB buffer (already holding a background, or
/// white).
fn render_rgb<P: Picture>(picture: &P, rgb: &mut [u8]) -> anyhow::Result<()> {
    register_fonts();
    let size = picture.size();
    let backend: BitMapBackend<'_> = BitMapBackend::with_buffer_and_format(rgb, size).map_err(err)?;
    let root = backend.into_drawing_area();
    picture.draw(&root).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Writes `stem.png`, and `stem.svg` with `svg`; the paths written.
pub fn save<P: Picture>(picture: &P, stem: &Path, svg: bool) -> anyhow::Result<Vec<PathBuf>> {
    let (w, h) = picture.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    render_rgb(picture, &mut rgb)?;
    let png = stem.with_extension("png");
    crate::image_files::save_png(&png, w, h, rgb).with_context(|| format!("writing {}", png.display()))?;
    let mut written = vec![png];
    if svg {
        let path = stem.with_extension("svg");
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            picture.draw(&root).map_err(err)?;
            root.present().map_err(err)?;
        }
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// The colour a histogram bin stands for: its slice of Y and the signs of Cb
/// and Cr (bins 0 and 1: dark and bright grey).
pub fn bin_colour(params: &HistogramParams, bin: usize) -> RGBColor {
    let (c1, c2) = (f64::from(params.c1), f64::from(params.c2));
    let slice_y = [c1 * 0.5, (c1 + c2) * 0.5, (c2 + 255.0) * 0.5];
    let ycbcr = match bin {
        0 => [slice_y[0] as u8, 128, 128],
        1 => [slice_y[2] as u8, 128, 128],
        b => {
            let slice = (b - 2) % 3;
            let q = (b - 2) / 3;
            let cb = if q % 2 == 0 { 168 } else { 88 };
            let cr = if q < 2 { 168 } else { 88 };
            [slice_y[slice] as u8, cb, cr]
        }
    };
    let [r, g, b] = ycbcr_to_rgb(ycbcr);
    RGBColor(r, g, b)
}

/// The mean colour of a histogram (the bins' colours weighted).
fn histogram_colour(params: &HistogramParams, h: &[f32; BINS]) -> RGBColor {
    let mut acc = [0.0f64; 3];
    let mut total = 0.0;
    for (b, &v) in h.iter().enumerate() {
        let c = bin_colour(params, b);
        let v = f64::from(v.max(0.0));
        acc[0] += v * f64::from(c.0);
        acc[1] += v * f64::from(c.1);
        acc[2] += v * f64::from(c.2);
        total += v;
    }
    if total <= 0.0 {
        return RGBColor(200, 200, 200);
    }
    RGBColor(
        (acc[0] / total) as u8,
        (acc[1] / total) as u8,
        (acc[2] / total) as u8,
    )
}

/// One sample of the confidences.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfidenceSample {
    /// Seconds.
    pub time: f64,
    pub current: f64,
    pub mirrored: f64,
}

/// The confidence history of one robot (Fig. 5, Fig. 6 c, d).
#[derive(Clone, Debug)]
pub struct ConfidenceHistory<'a> {
    pub title: &'a str,
    pub samples: &'a [ConfidenceSample],
    /// The behaviour controller's commands, with their time.
    pub commands: &'a [(f64, Command)],
    /// Spans of time in which the robot's pose was mirrored (shaded).
    pub mirrored_spans: &'a [(f64, f64)],
}

fn command_name(c: Command) -> &'static str {
    match c {
        Command::FlipPose => "flip pose",
        Command::PurgeReflection => "purge reflection",
        Command::ResetOrientation => "reset orientation",
    }
}

impl Picture for ConfidenceHistory<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 420)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let t0 = self.samples.first().map_or(0.0, |s| s.time);
        let t1 = self.samples.last().map_or(1.0, |s| s.time).max(t0 + 1.0);
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(t0..t1, 0.0..1.05)?;
        chart
            .configure_mesh()
            .x_desc("time, s")
            .y_desc("confidence")
            .label_style((FONT, 15))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        chart
            .draw_series(self.mirrored_spans.iter().map(|&(a, b)| {
                Rectangle::new(
                    [(a.max(t0), 0.0), (b.min(t1), 1.05)],
                    RGBColor(255, 205, 205).filled(),
                )
            }))?
            .label("pose mirrored")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], RGBColor(255, 205, 205).filled()));
        let blue = RGBColor(30, 90, 200);
        let red = RGBColor(210, 40, 40);
        chart
            .draw_series(LineSeries::new(
                self.samples.iter().map(|s| (s.time, s.current)),
                blue.stroke_width(2),
            ))?
            .label("current pose")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                self.samples.iter().map(|s| (s.time, s.mirrored)),
                red.stroke_width(2),
            ))?
            .label("mirrored pose")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], red.stroke_width(2)));
        for &(t, c) in self.commands {
            if !(t0..=t1).contains(&t) {
                continue;
            }
            let colour = match c {
                Command::FlipPose => RGBColor(0, 140, 0),
                Command::PurgeReflection => RGBColor(150, 0, 150),
                Command::ResetOrientation => RGBColor(200, 120, 0),
            };
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(t, 0.0), (t, 1.0)],
                colour.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                command_name(c),
                (t, 1.04),
                (FONT, 14).into_font().color(&colour),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// The background model, the cylinder unrolled (Fig. 3, Fig. 4 a).
#[derive(Clone, Debug)]
pub struct ModelPicture<'a> {
    pub title: &'a str,
    pub model: &'a BackgroundModel,
    pub histogram: &'a HistogramParams,
    /// The first column and the number of columns shown with their histograms.
    pub sector: (u16, u16),
}

impl Picture for ModelPicture<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 760)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let g = self.model.geometry();
        let (columns, rows) = (g.columns, g.rows);
        let (top, bottom) = root.split_vertically(300);
        // The whole cylinder: azimuth across, height up, each tile in its mean
        // colour; unseen tiles hatched grey.
        let mut chart = ChartBuilder::on(&top)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..360.0, g.bottom..g.top)?;
        chart
            .configure_mesh()
            .x_desc("azimuth around the field centre, degrees (0: +x, towards the opponent goal)")
            .y_desc("height, m")
            .label_style((FONT, 14))
            .disable_mesh()
            .draw()?;
        let width_deg = 360.0 / f64::from(columns);
        let row_h = (g.top - g.bottom) / f64::from(rows);
        for row in 0..rows {
            for column in 0..columns {
                let t = self.model.tile(g.id(row, column));
                let a = f64::from(column) * width_deg;
                let y = g.bottom + f64::from(row) * row_h;
                let fill = if t.count == 0 {
                    RGBColor(235, 235, 235)
                } else {
                    histogram_colour(self.histogram, &t.mean)
                };
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a, y), (a + width_deg, y + row_h)],
                    fill.filled(),
                )))?;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a, y), (a + width_deg, y + row_h)],
                    WHITE.stroke_width(1),
                )))?;
                if t.count == 0 {
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(a, y), (a + width_deg, y + row_h)],
                        RGBColor(170, 170, 170),
                    )))?;
                }
            }
        }
        let (first, n) = self.sector;
        let n = n.clamp(1, columns);
        let a0 = f64::from(first) * width_deg;
        chart.draw_series(std::iter::once(Rectangle::new(
            [
                (a0, g.bottom),
                ((a0 + f64::from(n) * width_deg).min(360.0), g.top),
            ],
            BLACK.stroke_width(3),
        )))?;
        // The sector: each tile's histogram as bars in the bins' colours, with
        // its mean plus and minus one standard deviation.
        let cells = bottom
            .margin(10, 10, 50, 20)
            .split_evenly((usize::from(rows), usize::from(n)));
        for (k, cell) in cells.iter().enumerate() {
            // Top row of the picture is the top row of tiles.
            let row = rows - 1 - (k / usize::from(n)) as u16;
            let column = (first + (k % usize::from(n)) as u16) % columns;
            let t = self.model.tile(g.id(row, column));
            let caption = format!("col {column} row {row}, {} frames", t.count);
            let mut c = ChartBuilder::on(cell)
                .caption(caption, (FONT, 13))
                .margin(4)
                .x_label_area_size(14)
                .y_label_area_size(if k % usize::from(n) == 0 { 30 } else { 6 })
                .build_cartesian_2d(0.0..BINS as f64, 0.0..1.0)?;
            c.configure_mesh()
                .disable_mesh()
                .x_labels(0)
                .y_labels(if k % usize::from(n) == 0 { 3 } else { 0 })
                .label_style((FONT, 11))
                .draw()?;
            if t.count == 0 {
                continue;
            }
            for b in 0..BINS {
                let m = f64::from(t.mean[b]);
                let sd = f64::from(t.variance[b].max(0.0)).sqrt();
                let x = b as f64;
                c.draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.1, 0.0), (x + 0.9, m.min(1.0))],
                    bin_colour(self.histogram, b).filled(),
                )))?;
                c.draw_series(std::iter::once(PathElement::new(
                    vec![(x + 0.5, (m - sd).max(0.0)), (x + 0.5, (m + sd).min(1.0))],
                    BLACK.stroke_width(1),
                )))?;
            }
        }
        bottom.draw(&Text::new(
            "bars: mean histogram of the tile (bins in their colours: dark, bright, then Y slices x chroma quadrants); lines: +/- one standard deviation",
            (20, 760 - 300 - 30),
            (FONT, 14),
        ))?;
        Ok(())
    }
}

/// A robot in the [`TopView`].
#[derive(Clone, Debug)]
pub struct TopRobot {
    pub truth: RobotPose,
    pub estimate: RobotPose,
    pub colour: [u8; 3],
    pub label: String,
}

/// The field from above (Fig. 4 c style): lines, the tile cylinder, the robots
/// (filled: where they are; open: where they believe they are), one robot's
/// self-localization particles and its view-direction particles on the cylinder.
#[derive(Clone, Debug)]
pub struct TopView<'a> {
    pub title: &'a str,
    /// Field lines (x0, y0, x1, y1) and circles (centre, radius), metres.
    pub lines: &'a [[f64; 4]],
    pub circles: &'a [([f64; 2], f64)],
    /// The carpet's half length and half width.
    pub carpet: [f64; 2],
    /// The tile cylinder's radius.
    pub radius: f64,
    pub robots: &'a [TopRobot],
    /// Self-localization particles (x, y, theta) of the robot shown.
    pub particles: &'a [(f64, f64, f64)],
    /// View-direction particles: azimuth on the cylinder (around the field
    /// centre) and weight.
    pub view_particles: &'a [(f64, f64)],
}

impl Picture for TopView<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let r = self.radius + 0.6;
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(-r..r, -r..r)?;
        chart
            .configure_mesh()
            .x_desc("x, m")
            .y_desc("y, m")
            .label_style((FONT, 14))
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        let [cl, cw] = self.carpet;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(-cl, -cw), (cl, cw)],
            RGBColor(60, 150, 60).filled(),
        )))?;
        let line = WHITE.stroke_width(2);
        chart.draw_series(
            self.lines
                .iter()
                .map(|s| PathElement::new(vec![(s[0], s[1]), (s[2], s[3])], line)),
        )?;
        let circle = |c: [f64; 2], radius: f64, n: usize| -> Vec<(f64, f64)> {
            (0..=n)
                .map(|k| {
                    let a = k as f64 / n as f64 * std::f64::consts::TAU;
                    (c[0] + radius * a.cos(), c[1] + radius * a.sin())
                })
                .collect()
        };
        for &(c, radius) in self.circles {
            chart.draw_series(std::iter::once(PathElement::new(circle(c, radius, 64), line)))?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                circle([0.0, 0.0], self.radius, 180),
                RGBColor(120, 120, 120).stroke_width(2),
            )))?
            .label("tile cylinder")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], RGBColor(120, 120, 120).stroke_width(2))
            });
        let grey = RGBColor(40, 40, 40);
        chart
            .draw_series(
                self.particles
                    .iter()
                    .map(|&(x, y, _)| Circle::new((x, y), 2, grey.filled())),
            )?
            .label("self-localization particles")
            .legend(move |(x, y)| Circle::new((x + 9, y), 3, grey.filled()));
        chart.draw_series(self.particles.iter().map(|&(x, y, t)| {
            PathElement::new(
                vec![(x, y), (x + 0.15 * t.cos(), y + 0.15 * t.sin())],
                grey.mix(0.6),
            )
        }))?;
        let max_w = self
            .view_particles
            .iter()
            .map(|p| p.1)
            .fold(0.0, f64::max)
            .max(1e-12);
        let orange = RGBColor(240, 120, 0);
        chart
            .draw_series(self.view_particles.iter().map(|&(a, w)| {
                let size = 2 + (4.0 * w / max_w) as i32;
                Circle::new(
                    (self.radius * a.cos(), self.radius * a.sin()),
                    size,
                    orange.filled(),
                )
            }))?
            .label("view-direction particles")
            .legend(move |(x, y)| Circle::new((x + 9, y), 4, orange.filled()));
        for robot in self.robots {
            let [cr, cg, cb] = robot.colour;
            let colour = RGBColor(cr, cg, cb);
            let arrow = |p: &RobotPose, len: f64| {
                vec![
                    (p.x(), p.y()),
                    (p.x() + len * p.theta().cos(), p.y() + len * p.theta().sin()),
                ]
            };
            chart.draw_series(std::iter::once(Circle::new(
                (robot.truth.x(), robot.truth.y()),
                7,
                colour.filled(),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                arrow(&robot.truth, 0.5),
                colour.stroke_width(3),
            )))?;
            chart.draw_series(std::iter::once(Circle::new(
                (robot.estimate.x(), robot.estimate.y()),
                7,
                colour.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                arrow(&robot.estimate, 0.5),
                colour.stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                robot.label.clone(),
                (robot.truth.x() + 0.15, robot.truth.y() + 0.15),
                (FONT, 14).into_font().color(&colour),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.draw(&Text::new(
            "filled: true pose; open: believed pose",
            (620, 52),
            (FONT, 14),
        ))?;
        Ok(())
    }
}

/// A camera image with the projected tiles and their perceived histograms
/// (Fig. 4 b); with a model, the model's mean of each tile as black ticks. Each
/// tile's bars are scaled to its tallest bar.
#[derive(Clone, Debug)]
pub struct CameraOverlay<'a> {
    /// RGB8 pixels, `width` x `height`.
    pub rgb: &'a [u8],
    pub width: u32,
    pub height: u32,
    pub views: &'a [TileView],
    pub percepts: &'a [Percept],
    pub histogram: &'a HistogramParams,
    pub model: Option<&'a BackgroundModel>,
    pub caption: String,
}

impl CameraOverlay<'_> {
    /// The picture is the image scaled up to at least 640 pixels wide.
    fn scale(&self) -> u32 {
        (640 / self.width.max(1)).max(1)
    }

    /// Writes the PNG at `path`.
    pub fn save_png(&self, path: &Path) -> anyhow::Result<()> {
        let (w, h) = self.size();
        let s = self.scale() as usize;
        let expected = self.width as usize * self.height as usize * 3;
        if self.rgb.len() != expected {
            anyhow::bail!("the image has {} bytes, expected {expected}", self.rgb.len());
        }
        // The image, scaled by repeating pixels, is the background.
        let mut rgb = vec![0u8; w as usize * h as usize * 3];
        let row_bytes = w as usize * 3;
        for v in 0..self.height as usize {
            for u in 0..self.width as usize {
                let src = &self.rgb[(v * self.width as usize + u) * 3..][..3];
                for dv in 0..s {
                    for du in 0..s {
                        let at = (v * s + dv) * row_bytes + (u * s + du) * 3;
                        rgb[at..at + 3].copy_from_slice(src);
                    }
                }
            }
        }
        render_rgb(self, &mut rgb)?;
        crate::image_files::save_png(path, w, h, rgb).with_context(|| format!("writing {}", path.display()))
    }
}

impl Picture for CameraOverlay<'_> {
    fn size(&self) -> (u32, u32) {
        let s = self.scale();
        (self.width * s, self.height * s)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let s = f64::from(self.scale());
        let px = |p: [f64; 2]| ((p[0] * s) as i32, (p[1] * s) as i32);
        for view in self.views {
            let mut pts: Vec<(i32, i32)> = view.polygon.points().iter().map(|&p| px(p)).collect();
            if pts.len() < 3 {
                continue;
            }
            let used = self.percepts.iter().find(|p| p.tile == view.id);
            let colour = if used.is_some() {
                YELLOW
            } else {
                RGBColor(160, 160, 160)
            };
            if let Some(&first) = pts.first() {
                pts.push(first);
            }
            root.draw(&PathElement::new(pts.clone(), colour.stroke_width(2)))?;
            let Some(percept) = used else { continue };
            // The histogram in a box at the bottom of the tile's bounding box.
            let (x0, x1) = pts
                .iter()
                .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (y0, y1) = pts
                .iter()
                .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let bw = ((x1 - x0 - 8) / BINS as i32).clamp(3, 8);
            let bh = ((y1 - y0) * 3 / 5).clamp(24, 90);
            let bx = x0 + ((x1 - x0) - bw * BINS as i32) / 2;
            let by = (y1 - 4).min(root.dim_in_pixel().1 as i32 - 4);
            root.draw(&Rectangle::new(
                [(bx - 2, by - bh - 2), (bx + bw * BINS as i32 + 2, by + 2)],
                WHITE.mix(0.75).filled(),
            ))?;
            let model_tile = self.model.map(|m| m.tile(view.id)).filter(|t| t.count > 0);
            // The box's height is the tallest bar of the two.
            let tallest = (0..BINS)
                .map(|b| f64::from(percept.histogram[b].max(model_tile.map_or(0.0, |t| t.mean[b]))))
                .fold(0.05, f64::max)
                .min(1.0);
            for b in 0..BINS {
                let v = (f64::from(percept.histogram[b]) / tallest).clamp(0.0, 1.0);
                let x = bx + b as i32 * bw;
                let top = by - (v * f64::from(bh)) as i32;
                root.draw(&Rectangle::new(
                    [(x, top), (x + bw - 1, by)],
                    bin_colour(self.histogram, b).filled(),
                ))?;
                if let Some(t) = model_tile {
                    let m = (f64::from(t.mean[b]) / tallest).clamp(0.0, 1.0);
                    let y = by - (m * f64::from(bh)) as i32;
                    root.draw(&PathElement::new(
                        vec![(x, y), (x + bw - 1, y)],
                        BLACK.stroke_width(2),
                    ))?;
                }
            }
        }
        root.draw(&Rectangle::new(
            [(0, 0), (root.dim_in_pixel().0 as i32, 22)],
            WHITE.mix(0.8).filled(),
        ))?;
        root.draw(&Text::new(self.caption.clone(), (6, 4), (FONT, 15)))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tiles::TileParams;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ra-pictures-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn bin_colours_follow_the_layout_dark_bright_and_chroma_quadrants() {
        let p = HistogramParams::default();
        let dark = bin_colour(&p, 0);
        let bright = bin_colour(&p, 1);
        assert!(dark.0 < 80 && dark.0 == dark.1 && dark.1 == dark.2, "{dark:?}");
        assert!(bright.0 > 190, "{bright:?}");
        // Bin 3: middle slice, Cb+ Cr+ (magenta-ish: red and blue above green).
        let c = bin_colour(&p, 3);
        assert!(c.0 > c.1 && c.2 > c.1, "{c:?}");
        // Bin 12: middle slice, Cb- Cr- (green above red and blue).
        let c = bin_colour(&p, 12);
        assert!(c.1 > c.0 && c.1 > c.2, "{c:?}");
    }

    #[test]
    fn a_confidence_history_is_written_as_png_and_svg_with_its_commands_named() {
        let samples: Vec<ConfidenceSample> = (0..50)
            .map(|k| ConfidenceSample {
                time: f64::from(k) * 0.1,
                current: f64::from(k) / 50.0,
                mirrored: 1.0 - f64::from(k) / 50.0,
            })
            .collect();
        let picture = ConfidenceHistory {
            title: "test",
            samples: &samples,
            commands: &[(2.5, Command::FlipPose)],
            mirrored_spans: &[(0.0, 2.5)],
        };
        let dir = temp_dir("history");
        let written = save(&picture, &dir.join("history"), true).unwrap();
        assert_eq!(written.len(), 2);
        let png = image::open(&written[0]).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), picture.size());
        // The shaded span is there: light red pixels.
        assert!(png.pixels().any(|p| p.0 == [255, 205, 205]));
        let svg = std::fs::read_to_string(&written[1]).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40.min(svg.len())]);
        assert!(svg.contains("flip pose"));
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn the_model_picture_paints_a_learned_tile_in_its_colour_and_leaves_unseen_tiles_grey() {
        let tiles = TileParams::default();
        let mut model = BackgroundModel::new(&tiles);
        let mut h = [0.0f32; BINS];
        h[12] = 1.0;
        let id = tiles.id(0, 0);
        model.set_tile(
            id,
            crate::model::TileStats {
                count: 10,
                mean: h,
                variance: [0.01; BINS],
            },
        );
        let p = HistogramParams::default();
        let picture = ModelPicture {
            title: "model",
            model: &model,
            histogram: &p,
            sector: (0, 6),
        };
        let mut rgb = vec![255u8; (1200 * 760 * 3) as usize];
        render_rgb(&picture, &mut rgb).unwrap();
        let green = bin_colour(&p, 12);
        let count = |c: RGBColor| rgb.chunks(3).filter(|px| px == &[c.0, c.1, c.2]).count();
        assert!(count(green) > 500, "the learned tile and its bar");
        assert!(count(RGBColor(235, 235, 235)) > 10_000, "unseen tiles");
    }
}
