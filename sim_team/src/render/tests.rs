//! The renderer's tests.

use super::*;
use proptest::prelude::*;
use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, TorsoTilt};
use robot_agent::frames::RobotPose;

fn render(pose: RobotPose, head: HeadAngles, bodies: &[SceneObject]) -> YuyvBuffer {
    let params = CameraParams::default();
    let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
    let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
    let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
    r.render(&Venue::procedural(1), &cam, bodies, &Effects::default(), &mut out);
    out
}

#[test]
fn looking_down_at_the_centre_spot_shows_carpet_and_the_centre_circle() {
    let img = render(
        RobotPose::new(-1.5, 0.0, 0.0),
        HeadAngles { yaw: 0.0, pitch: 0.5 },
        &[],
    );
    let carpet = rgb_to_ycbcr_u8([40, 120, 50]);
    let line = rgb_to_ycbcr_u8([235, 240, 235]);
    let v = img.view();
    let mut n_carpet = 0;
    let mut n_line = 0;
    for y in 0..120 {
        for x in 0..160 {
            let p = v.pixel(x, y);
            n_carpet += usize::from(p[0] == carpet[0]);
            n_line += usize::from(p[0] == line[0]);
        }
    }
    assert!(n_carpet > 160 * 120 / 2, "{n_carpet}");
    assert!(n_line > 50, "{n_line}");
}

#[test]
fn camera_noise_has_its_standard_deviation_and_no_correlation_between_neighbours() {
    let params = CameraParams::default();
    let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
    let pose = RobotPose::new(-3.0, -2.0, 0.5);
    let cam = camera_pose(
        &pose,
        HeadAngles { yaw: 0.0, pitch: 0.1 },
        TorsoTilt::default(),
        &params,
    );
    let venue = Venue::procedural(1);
    let mut image = |noise: f64, noise_seed: u64| {
        let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).expect("an image");
        let fx = Effects {
            noise,
            noise_seed,
            ..Effects::default()
        };
        r.render(&venue, &cam, &[], &fx, &mut out);
        out
    };
    let clean = image(0.0, 7);
    let noisy = image(3.0, 7);
    // Differences in Y where the clean image is far from the ends of the range.
    let (w, h) = (160usize, 120usize);
    let diff = |x: usize, y: usize| -> Option<f64> {
        let c = clean.view().pixel(x as u32, y as u32)[0];
        (12..=243)
            .contains(&c)
            .then(|| f64::from(noisy.view().pixel(x as u32, y as u32)[0]) - f64::from(c))
    };
    let all: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter_map(|(x, y)| diff(x, y))
        .collect();
    assert!(all.len() > w * h / 2, "{} pixels", all.len());
    let n = all.len() as f64;
    let mean = all.iter().sum::<f64>() / n;
    let var = all.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
    assert!(mean.abs() < 0.6, "mean {mean}");
    assert!(
        (var.sqrt() - 3.0).abs() < 0.3,
        "standard deviation {}",
        var.sqrt()
    );
    // Neighbours along a row (the two pixels of a YUYV pair too) and down a
    // column are independent.
    let correlation = |dx: usize, dy: usize| {
        let pairs: Vec<(f64, f64)> = (0..h - dy)
            .flat_map(|y| (0..w - dx).map(move |x| (x, y)))
            .filter_map(|(x, y)| Some((diff(x, y)? - mean, diff(x + dx, y + dy)? - mean)))
            .collect();
        pairs.iter().map(|(a, b)| a * b).sum::<f64>() / (pairs.len() as f64 * var)
    };
    for (dx, dy) in [(1, 0), (2, 0), (0, 1)] {
        let c = correlation(dx, dy);
        assert!(c.abs() < 0.05, "correlation {c} at ({dx}, {dy})");
    }
    // Another seed, other noise.
    let other = image(3.0, 8);
    assert_ne!(other.data, noisy.data);
}

#[test]
fn a_robot_in_front_of_the_camera_hides_the_background() {
    let pose = RobotPose::new(0.0, 0.0, 0.0);
    let head = HeadAngles { yaw: 0.0, pitch: 0.0 };
    let free = render(pose, head, &[]);
    let red = rgb_to_ycbcr_u8([200, 30, 30]);
    let blocked = render(
        pose,
        head,
        &[SceneObject::Robot {
            x: 1.0,
            y: 0.0,
            colour: red,
            fallen: false,
        }],
    );
    // The jersey is at 0.25..0.45 m, below the camera at 0.5 m: below the centre.
    let p = blocked.view().pixel(80, 70);
    assert_eq!(p, red);
    assert_ne!(free.view().pixel(80, 70), red);
}

#[test]
fn walking_spectators_change_the_view_of_a_wall_over_time() {
    let params = CameraParams::default();
    let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
    let venue = Venue::procedural(1);
    let cam = camera_pose(
        &RobotPose::new(0.0, 0.0, 0.0),
        HeadAngles {
            yaw: 0.0,
            pitch: -0.2,
        },
        TorsoTilt::default(),
        &params,
    );
    let mut shot = |spectators: f64, time: f64| {
        let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
        let fx = Effects {
            spectators,
            time,
            ..Effects::default()
        };
        r.render(&venue, &cam, &[], &fx, &mut out);
        out
    };
    assert_eq!(shot(0.0, 0.0), shot(0.0, 17.0), "no spectators: a still hall");
    let mut changed = false;
    for t in [5.0, 10.0, 15.0, 20.0, 25.0] {
        changed |= shot(1.0, 0.0) != shot(1.0, t);
    }
    assert!(changed, "the spectators never moved in view");
}

#[test]
fn the_open_floor_lies_inside_the_hall_and_no_wall_crosses_it() {
    let venue = Venue::procedural(1);
    let r = open_floor(&venue, [0.0, 0.0, 0.5]).expect("the centre is open");
    assert!(r[2] > 8.0 && r[2] < 9.0 && r[3] > 6.0 && r[3] < 7.0, "{r:?}");
    for w in &venue.walls {
        assert!(!segment_meets_rect(w.from, w.to, r));
    }
    assert!(segment_meets_rect([-10.0, 0.0], [10.0, 0.0], r));
    assert!(!segment_meets_rect([-10.0, 8.0], [10.0, 8.0], r));
    // A camera outside every wall gets no shortcut.
    assert_eq!(open_floor(&venue, [20.0, 0.0, 0.5]), None);
}

/// A scene for the shortcut tests: a camera anywhere in the hall (also off
/// the field, low, looking up or down), robots standing or lying near it
/// (also overlapping it), the ball, spectators, lighting, noise and motion
/// blur.
fn scene() -> impl Strategy<Value = (RobotPose, HeadAngles, Vec<SceneObject>, Effects)> {
    let body = (-1.5f64..1.5, -1.5f64..1.5, any::<bool>(), 0u8..3)
        .prop_map(|(dx, dy, fallen, kind)| (dx, dy, fallen, kind));
    (
        (-8.5f64..8.5, -6.5f64..6.5, -3.2f64..3.2),
        (-2.0f64..2.0, -0.6f64..0.7),
        proptest::collection::vec(body, 0..6),
        (
            0.7f64..1.3,
            -10.0f64..10.0,
            0.0f64..3.0,
            any::<u64>(),
            0.0f64..1.0,
            0.0f64..60.0,
        ),
        prop_oneof![Just(0.0), 1.0f64..4.0],
    )
        .prop_map(
            |((x, y, theta), (yaw, pitch), bodies, (gain, wb, noise, seed, spectators, time), blur_px)| {
                let bodies = bodies
                    .into_iter()
                    .map(|(dx, dy, fallen, kind)| match kind {
                        0 => SceneObject::Ball { x: x + dx, y: y + dy },
                        _ => SceneObject::Robot {
                            x: x + dx,
                            y: y + dy,
                            colour: rgb_to_ycbcr_u8([200, 30, 30]),
                            fallen,
                        },
                    })
                    .collect();
                let fx = Effects {
                    gain,
                    white_balance: [wb, -wb],
                    noise,
                    noise_seed: seed,
                    spectators,
                    time,
                    blur_px,
                };
                (RobotPose::new(x, y, theta), HeadAngles { yaw, pitch }, bodies, fx)
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The open floor, the walls culled by direction, the spectators' index
    /// and the objects' screen rectangles only save work: every pixel is the
    /// same as when every ray tests everything.
    #[test]
    fn the_shortcuts_change_no_pixel((pose, head, bodies, fx) in scene(), seed in 1u64..4) {
        let params = CameraParams::default();
        let venue = Venue::procedural(seed);
        let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(64, 48));
        let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
        let mut fast = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
        r.render(&venue, &cam, &bodies, &fx, &mut fast);
        let mut slow = fast.clone();
        r.exhaustive = true;
        r.render(&venue, &cam, &bodies, &fx, &mut slow);
        prop_assert!(fast == slow, "{pose:?} {head:?} {bodies:?}");
    }
}

#[test]
fn the_shortcuts_change_no_pixel_of_a_game_like_view() {
    // A robot beside a goal, the crossbar reaching behind the camera, the
    // other goal far away, a robot close in front: the cases the screen
    // rectangles once gave up on (the whole image).
    let params = CameraParams::default();
    let venue = Venue::procedural(1);
    let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
    let bodies = [
        SceneObject::Robot {
            x: 4.0,
            y: 0.4,
            colour: rgb_to_ycbcr_u8([30, 30, 200]),
            fallen: false,
        },
        SceneObject::Ball { x: 3.7, y: -0.2 },
    ];
    for yaw in [-1.6, -0.8, 0.0, 0.8, 1.6] {
        let cam = camera_pose(
            &RobotPose::new(4.4, 0.0, 1.2),
            HeadAngles { yaw, pitch: 0.1 },
            TorsoTilt::default(),
            &params,
        );
        let mut fast = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
        r.render(&venue, &cam, &bodies, &Effects::default(), &mut fast);
        let mut slow = fast.clone();
        r.exhaustive = true;
        r.render(&venue, &cam, &bodies, &Effects::default(), &mut slow);
        r.exhaustive = false;
        assert_eq!(fast, slow, "yaw {yaw}");
    }
}

#[test]
fn a_box_behind_the_camera_has_no_screen_rectangle_and_one_around_it_the_whole_image() {
    let params = CameraParams::default();
    let intr = Intrinsics::from_params(&params).scaled_to(64, 48);
    let cam = camera_pose(
        &RobotPose::new(0.0, 0.0, 0.0),
        HeadAngles { yaw: 0.0, pitch: 0.0 },
        TorsoTilt::default(),
        &params,
    );
    assert_eq!(
        screen_rect(&intr, &cam, [-2.0, -0.1, 0.0], [-1.0, 0.1, 0.5]),
        None
    );
    assert_eq!(
        screen_rect(&intr, &cam, [-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]),
        Some([0, 64, 0, 48])
    );
    // A post beside the camera, reaching behind it: a part of the image.
    let [u0, u1, v0, v1] = screen_rect(&intr, &cam, [-0.5, 0.3, 0.0], [1.0, 0.4, 0.9]).expect("in view");
    assert!(u1 - u0 < 64 && v1 > v0, "{:?}", [u0, u1, v0, v1]);
}

#[test]
fn motion_blur_over_two_pixels_averages_each_pixel_with_its_left_neighbour() {
    let mut img = YuyvBuffer::filled(8, 1, [100, 128, 128]).unwrap();
    img.set_pixel(4, 0, [200, 128, 128]);
    motion_blur(&mut img, 2.0);
    let y: Vec<u8> = (0..8).map(|u| img.view().pixel(u, 0)[0]).collect();
    assert_eq!(y, [100, 100, 100, 100, 150, 150, 100, 100]);
}

#[test]
fn motion_blur_keeps_flat_regions_and_smears_edges() {
    let mut img = YuyvBuffer::filled(16, 2, [100, 128, 128]).unwrap();
    for x in 8..16 {
        img.set_pixel(x, 0, [200, 128, 128]);
        img.set_pixel(x, 1, [200, 128, 128]);
    }
    motion_blur(&mut img, 4.0);
    let v = img.view();
    assert_eq!(v.pixel(1, 0)[0], 100);
    assert_eq!(v.pixel(14, 1)[0], 200);
    let edge = v.pixel(8, 0)[0];
    assert!(edge > 100 && edge < 200, "{edge}");
}

#[test]
fn the_mirrored_pose_sees_the_same_field_but_another_room() {
    let pose = RobotPose::new(2.0, 1.0, 2.8);
    let head = HeadAngles {
        yaw: 0.0,
        pitch: 0.35,
    };
    let a = render(pose, head, &[]);
    let b = render(pose.mirrored(), head, &[]);
    // Rows that see only the floor are identical; the upper rows differ.
    let row = |img: &YuyvBuffer, v: u32| img.view().row(v).to_vec();
    assert_eq!(row(&a, 119), row(&b, 119));
    assert!((0..20).any(|v| row(&a, v) != row(&b, v)));
}

/// The colour of the centre pixel of a 160 x 120 image of `venue` from a
/// camera at `pose` with `head`.
fn centre_pixel(venue: &Venue, pose: RobotPose, head: HeadAngles, bodies: &[SceneObject]) -> [u8; 3] {
    let params = CameraParams::default();
    let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
    let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
    let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).expect("an image");
    r.render(venue, &cam, bodies, &Effects::default(), &mut out);
    out.view().pixel(80, 60)
}

#[test]
fn beyond_the_border_lies_the_neighbouring_fields_carpet_and_a_person_hides_what_is_behind() {
    // From the touchline, looking across the gap at the ground 3 m away: our
    // hall's floor, or a neighbouring field's carpet.
    let pose = RobotPose::new(1.0, 3.0, std::f64::consts::FRAC_PI_2);
    let down = HeadAngles {
        yaw: 0.0,
        pitch: 0.12,
    };
    let carpet = rgb_to_ycbcr_u8([40, 120, 50]);
    let plain = Venue::procedural_hall(1, [9.0, 13.0]);
    let crowded = Venue::with_neighbours(1);
    assert_eq!(centre_pixel(&plain, pose, down, &[])[0], plain.floor[0]);
    let seen = centre_pixel(&crowded, pose, down, &[]);
    let line = rgb_to_ycbcr_u8([235, 240, 235]);
    assert!(seen == carpet || seen == line, "{seen:?}");
    let shirt = rgb_to_ycbcr_u8([200, 40, 40]);
    let person = SceneObject::Person {
        x: 1.0,
        y: 4.5,
        shirt,
        trousers: rgb_to_ycbcr_u8([30, 30, 35]),
    };
    let up = HeadAngles {
        yaw: 0.0,
        pitch: -0.3,
    };
    assert_eq!(
        centre_pixel(&crowded, pose, up, &[person]),
        shirt,
        "the person's shirt"
    );
    let post = SceneObject::Post { x: 1.0, y: 4.5 };
    let white = rgb_to_ycbcr_u8([245, 245, 245]);
    let low = HeadAngles {
        yaw: 0.0,
        pitch: 0.15,
    };
    assert_eq!(centre_pixel(&crowded, pose, low, &[post]), white, "a goal post");
}
