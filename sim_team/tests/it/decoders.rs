//! The venue file decoder returns a venue or a typed error for any text (see
//! `protocol::testkit`; `scripts/fuzz-long` runs a million inputs).

use protocol::testkit::{fuzz, mutations};

#[test]
fn the_venue_file_decoder_returns_a_venue_or_an_error_for_any_text() {
    let dir = std::env::temp_dir().join(format!("sim_team_venue_fuzz_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let rgb: Vec<u8> = (0..8 * 4).flat_map(|i| [i as u8 * 7, 90, 200]).collect();
    robot_agent::image_files::save_png(&dir.join("a.png"), 8, 4, rgb).expect("png");
    let valid = br#"
[[wall]]
image = "a.png"
from = [-6.0, -5.0]
to = [6.0, -5.0]
bottom = 0.0
top = 4.0
crop = [0, 0, 8, 2]
[panorama]
image = "a.png"
radius = 7.0
bottom = 0.0
top = 3.0
[ceiling]
rgb = [200, 200, 190]
height = 4.5
[floor]
rgb = [120, 120, 120]
[spectators]
count = 3
"#
    .to_vec();
    fuzz("venue file", mutations(valid, 512), |bytes| {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(v) = sim_team::venue_file::parse(&text, "fuzz.toml", &dir) {
            proptest::prop_assert!(!v.walls.is_empty() || v.panorama.is_some());
        }
        Ok(())
    });
    std::fs::remove_dir_all(&dir).ok();
}
