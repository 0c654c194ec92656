//! Venues from image files, described by a TOML file (paths relative to it):
//!
//! ```toml
//! # each wall is a vertical quad; its image's left edge is at `from`, seen from inside
//! [[wall]]
//! image = "left.jpg"
//! from = [-6.0, -5.0]
//! to = [6.0, -5.0]
//! bottom = 0.0
//! top = 4.0
//! crop = [0, 0, 640, 200]   # optional: the pixels used, [x0, y0, x1, y1)
//!
//! # optional: a cylindrical panorama around the centre spot instead of (or besides)
//! # walls; equirectangular, its left edge at azimuth 0 (+x), azimuth growing
//! # counter-clockwise to the right (set `clockwise = true` for a panorama
//! # photographed from inside turning right)
//! [panorama]
//! image = "hall.jpg"
//! radius = 7.0
//! bottom = 0.0
//! top = 4.0
//!
//! [ceiling]              # optional: stretched over the walls' bounding box
//! image = "ceiling.jpg"  # or rgb = [230, 230, 225]
//! height = 4.0
//!
//! [floor]                # optional: colour of the floor beyond the carpet
//! rgb = [120, 120, 120]
//!
//! [spectators]           # optional: people walking in front of the walls
//! count = 16
//! seed = 1
//! ```

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_agent::yuyv::rgb_to_ycbcr_u8;
use serde::Deserialize;
use thiserror::Error;

use crate::venue::{spectators, Ceiling, Panorama, Texture, Venue, Wall};

/// Why a venue file was refused.
#[derive(Debug, Error)]
pub enum VenueError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error("{path}: {source}")]
    Image {
        path: String,
        #[source]
        source: robot_agent::image_files::ImageFileError,
    },
}

/// Largest venue file read, bytes.
pub const MAX_VENUE_FILE_BYTES: u64 = 1 << 20;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VenueFile {
    #[serde(default)]
    wall: Vec<WallEntry>,
    panorama: Option<PanoramaEntry>,
    ceiling: Option<CeilingEntry>,
    floor: Option<FloorEntry>,
    spectators: Option<SpectatorEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WallEntry {
    image: PathBuf,
    from: [f64; 2],
    to: [f64; 2],
    bottom: f64,
    top: f64,
    crop: Option<[u32; 4]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PanoramaEntry {
    image: PathBuf,
    radius: f64,
    bottom: f64,
    top: f64,
    #[serde(default)]
    clockwise: bool,
    crop: Option<[u32; 4]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CeilingEntry {
    image: Option<PathBuf>,
    rgb: Option<[u8; 3]>,
    height: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FloorEntry {
    rgb: [u8; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpectatorEntry {
    count: usize,
    #[serde(default)]
    seed: u64,
}

/// Loads a venue file and the images it names.
pub fn load(path: &Path) -> Result<Venue, VenueError> {
    let name = path.display().to_string();
    let io = |source| VenueError::Io {
        path: name.clone(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.len() > MAX_VENUE_FILE_BYTES {
        return Err(VenueError::Invalid {
            path: name,
            message: format!("{} bytes exceed the limit of {MAX_VENUE_FILE_BYTES}", meta.len()),
        });
    }
    let text = std::fs::read_to_string(path).map_err(io)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&text, &name, dir)
}

/// Parses venue TOML; image paths are relative to `dir`; `origin` names the file
/// in errors.
pub fn parse(text: &str, origin: &str, dir: &Path) -> Result<Venue, VenueError> {
    let file: VenueFile = toml::from_str(text).map_err(|e| VenueError::Parse {
        path: origin.to_string(),
        message: e.to_string(),
    })?;
    let invalid = |message: String| VenueError::Invalid {
        path: origin.to_string(),
        message,
    };
    if file.wall.is_empty() && file.panorama.is_none() {
        return Err(invalid(
            "a venue needs at least one [[wall]] or a [panorama]".into(),
        ));
    }
    let finite = |what: &str, v: &[f64]| {
        if v.iter().all(|x| x.is_finite() && x.abs() < 1000.0) {
            Ok(())
        } else {
            Err(invalid(format!(
                "{what}: numbers must be finite and within ±1000 m"
            )))
        }
    };
    let mut walls = Vec::new();
    let mut top_max: f64 = 0.0;
    let mut bounds = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for (i, w) in file.wall.iter().enumerate() {
        let what = format!("wall {}", i + 1);
        finite(&what, &[w.from[0], w.from[1], w.to[0], w.to[1], w.bottom, w.top])?;
        if (w.to[0] - w.from[0]).hypot(w.to[1] - w.from[1]) < 0.1 {
            return Err(invalid(format!(
                "{what}: `from` and `to` are less than 0.1 m apart"
            )));
        }
        if w.top <= w.bottom {
            return Err(invalid(format!(
                "{what}: top {} must lie above bottom {}",
                w.top, w.bottom
            )));
        }
        let texture = texture(&dir.join(&w.image), w.crop, &what, origin)?;
        top_max = top_max.max(w.top);
        for p in [w.from, w.to] {
            bounds = [
                bounds[0].min(p[0]),
                bounds[1].min(p[1]),
                bounds[2].max(p[0]),
                bounds[3].max(p[1]),
            ];
        }
        walls.push(Wall {
            from: w.from,
            to: w.to,
            bottom: w.bottom,
            top: w.top,
            texture,
        });
    }
    let panorama = match &file.panorama {
        Some(p) => {
            finite("panorama", &[p.radius, p.bottom, p.top])?;
            if p.radius < 1.0 || p.top <= p.bottom {
                return Err(invalid(
                    "panorama: radius must be at least 1 m and top above bottom".into(),
                ));
            }
            top_max = top_max.max(p.top);
            bounds = [
                bounds[0].min(-p.radius),
                bounds[1].min(-p.radius),
                bounds[2].max(p.radius),
                bounds[3].max(p.radius),
            ];
            Some(Panorama {
                radius: p.radius,
                bottom: p.bottom,
                top: p.top,
                clockwise: p.clockwise,
                texture: texture(&dir.join(&p.image), p.crop, "panorama", origin)?,
            })
        }
        None => None,
    };
    let (ceiling_height, ceiling_colour, ceiling) = match &file.ceiling {
        Some(c) => {
            finite("ceiling", &[c.height])?;
            if c.height <= 0.6 {
                return Err(invalid(format!("ceiling: height {} m is too low", c.height)));
            }
            let tex = match &c.image {
                Some(img) => Some(Ceiling {
                    bounds,
                    texture: texture(&dir.join(img), None, "ceiling", origin)?,
                }),
                None => None,
            };
            (c.height, rgb_to_ycbcr_u8(c.rgb.unwrap_or([230, 230, 225])), tex)
        }
        None => (top_max.max(2.0), rgb_to_ycbcr_u8([230, 230, 225]), None),
    };
    let figures = match &file.spectators {
        Some(s) if s.count > 1000 => {
            return Err(invalid(format!("spectators: count {} exceeds 1000", s.count)));
        }
        Some(s) => spectators(&mut ChaCha8Rng::seed_from_u64(s.seed), &walls, s.count),
        None => Vec::new(),
    };
    Ok(Venue {
        walls,
        figures,
        panorama,
        ceiling_texture: ceiling,
        ceiling_height,
        ceiling: ceiling_colour,
        floor: rgb_to_ycbcr_u8(file.floor.map_or([120, 118, 112], |f| f.rgb)),
        neighbour_fields: Vec::new(),
    })
}

/// Reads an image as a texture (YCbCr texels, row 0 at the top), cropped.
fn texture(path: &Path, crop: Option<[u32; 4]>, what: &str, origin: &str) -> Result<Texture, VenueError> {
    let img = robot_agent::image_files::load_image_file(path).map_err(|source| VenueError::Image {
        path: origin.to_string(),
        source,
    })?;
    let [x0, y0, x1, y1] = crop.unwrap_or([0, 0, img.width, img.height]);
    if x0 >= x1 || y0 >= y1 || x1 > img.width || y1 > img.height {
        return Err(VenueError::Invalid {
            path: origin.to_string(),
            message: format!(
                "{what}: crop [{x0}, {y0}, {x1}, {y1}] is empty or outside the {}x{} image {}",
                img.width,
                img.height,
                path.display()
            ),
        });
    }
    let view = img.view();
    let mut texels = Vec::with_capacity((x1 - x0) as usize * (y1 - y0) as usize);
    for v in y0..y1 {
        for u in x0..x1 {
            texels.push(view.pixel(u, v));
        }
    }
    Texture::from_texels((x1 - x0) as usize, (y1 - y0) as usize, texels).ok_or_else(|| VenueError::Invalid {
        path: origin.to_string(),
        message: format!("{what}: the image {} is too large for a texture", path.display()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_png(dir: &Path, name: &str, w: u32, h: u32, rgb: [u8; 3]) {
        let data: Vec<u8> = (0..w * h).flat_map(|_| rgb).collect();
        robot_agent::image_files::save_png(&dir.join(name), w, h, data).unwrap();
    }

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sim_team_venue_{name}_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_venue_file_with_walls_panorama_ceiling_and_floor_loads() {
        let dir = temp_dir("ok");
        write_png(&dir, "red.png", 8, 4, [200, 30, 30]);
        write_png(&dir, "blue.png", 16, 4, [30, 30, 200]);
        std::fs::write(
            dir.join("venue.toml"),
            r#"
[[wall]]
image = "red.png"
from = [-6.0, -5.0]
to = [6.0, -5.0]
bottom = 0.0
top = 4.0
crop = [0, 0, 8, 2]
[panorama]
image = "blue.png"
radius = 7.0
bottom = 0.0
top = 3.0
[ceiling]
image = "red.png"
height = 4.5
[floor]
rgb = [120, 120, 120]
[spectators]
count = 3
"#,
        )
        .unwrap();
        let v = load(&dir.join("venue.toml")).unwrap();
        assert_eq!(v.walls.len(), 1);
        assert_eq!((v.walls[0].texture.width(), v.walls[0].texture.height()), (8, 2));
        assert_eq!(
            v.walls[0].texture.sample(0.5, 0.5),
            rgb_to_ycbcr_u8([200, 30, 30])
        );
        assert!(v.panorama.is_some() && v.ceiling_texture.is_some());
        assert_eq!(v.ceiling_height, 4.5);
        assert_eq!(v.floor, rgb_to_ycbcr_u8([120, 120, 120]));
        assert_eq!(v.figures.len(), 3);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn errors_name_the_file_and_what_is_wrong() {
        let dir = temp_dir("bad");
        write_png(&dir, "a.png", 8, 4, [1, 2, 3]);
        let cases = [
            ("", "at least one"),
            ("[[wall]]\nimage = \"a.png\"\nfrom = [0.0, 0.0]\nto = [0.0, 0.0]\nbottom = 0.0\ntop = 1.0\n", "apart"),
            ("[[wall]]\nimage = \"a.png\"\nfrom = [0.0, 0.0]\nto = [5.0, 0.0]\nbottom = 2.0\ntop = 1.0\n", "above"),
            ("[[wall]]\nimage = \"missing.png\"\nfrom = [0.0, 0.0]\nto = [5.0, 0.0]\nbottom = 0.0\ntop = 1.0\n", "missing.png"),
            ("[[wall]]\nimage = \"a.png\"\nfrom = [0.0, 0.0]\nto = [5.0, 0.0]\nbottom = 0.0\ntop = 1.0\ncrop = [0, 0, 9, 4]\n", "crop"),
            ("[[wal]]\n", "wal"),
            ("[panorama]\nimage = \"a.png\"\nradius = nan\nbottom = 0.0\ntop = 1.0\n", "finite"),
        ];
        for (text, expected) in cases {
            let err = parse(text, "hall.toml", &dir).unwrap_err().to_string();
            assert!(
                err.contains("hall.toml") && err.contains(expected),
                "{text:?}: {err}"
            );
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn every_shipped_venue_file_parses() {
        // The images are in ../shared/data, which a fresh clone lacks: check the
        // TOML and that every image it names is where the file says, when present.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("venues");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&path).unwrap();
                let file: VenueFile =
                    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!file.wall.is_empty() || file.panorama.is_some());
                let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
                if data.is_dir() {
                    load(&path).unwrap_or_else(|e| panic!("{e}"));
                } else {
                    eprintln!("skipped loading {}: ../shared/data is missing", path.display());
                }
                n += 1;
            }
        }
        assert!(n >= 1);
    }
}
