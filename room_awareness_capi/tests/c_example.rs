//! The C example (`examples/c/example.c`) compiled against the committed header
//! and the static library, and run: on a synthetic frame and on a real NAO
//! frame of Nao-Team HTWK (`../shared/data/htwk`, skipped without it).

use std::path::{Path, PathBuf};
use std::process::Command;

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The static library cargo built for this test: beside it in
/// target/<profile>/deps (what `cargo test` builds), else in target/<profile>
/// (what `cargo build -p room_awareness_capi` leaves there).
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    let deps = exe.parent().expect("target/<profile>/deps");
    let candidates = [
        deps.join("libroom_awareness_capi.a"),
        deps.parent()
            .map_or_else(PathBuf::new, |d| d.join("libroom_awareness_capi.a")),
    ];
    candidates
        .iter()
        .find(|p| p.exists())
        .cloned()
        .unwrap_or_else(|| panic!("no libroom_awareness_capi.a in {candidates:?}"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ra-capi-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    dir
}

/// Compiles the example with `compiler` (`cc`, or `c++` to check that a C++
/// framework can include the header); returns the program.
fn compile(compiler: &str, dir: &Path) -> PathBuf {
    let program = dir.join(format!("example-{compiler}"));
    let mut cmd = Command::new(compiler);
    if compiler == "c++" {
        cmd.args(["-x", "c++", "-std=c++17"]);
    } else {
        cmd.arg("-std=c11");
    }
    let out = cmd
        .args(["-Wall", "-Wextra", "-Werror", "-I"])
        .arg(crate_dir().join("include"))
        .arg(crate_dir().join("examples/c/example.c"))
        .args(["-x", "none"])
        .arg(static_library())
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&program)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} cannot be run ({e}): .ci/run installs it"));
    assert!(
        out.status.success(),
        "{compiler} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    program
}

/// Runs the example and checks what it printed.
fn run_and_check(program: &Path, dir: &Path, frame: Option<&Path>) {
    let mut cmd = Command::new(program);
    cmd.arg(dir.join("model.rawm"));
    if let Some(f) = frame {
        cmd.arg(f).args(["640", "480"]);
    }
    let out = cmd.output().expect("the example runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "exit {:?}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    // A typo in the configuration: status 2, no handle, the field named.
    assert!(stdout.contains("bad config: status 2, handle NULL"), "{stdout}");
    assert!(stdout.contains("particels"), "{stdout}");
    // Every learning frame learned.
    assert!(stdout.contains("learned 30 of 30 frames"), "{stdout}");
    // The mirrored pose wins and the command is a flip.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("mirrored:"))
        .expect("the mirrored run");
    let after: i32 = line
        .rsplit("flip after ")
        .next()
        .and_then(|s| s.trim_end_matches(" frames").parse().ok())
        .expect("a frame count");
    assert!(after > 0, "{line}");
    // A short buffer: status 3 with the sizes.
    assert!(stdout.contains("short buffer: status 3"), "{stdout}");
    assert!(stdout.contains("614400"), "{stdout}");
    // The saved model loads into a new handle with the same tiles.
    let known = |prefix: &str, tail: &str| -> usize {
        stdout
            .lines()
            .find_map(|l| l.split(prefix).nth(1))
            .and_then(|s| s.split(tail).next())
            .and_then(|s| s.trim().parse().ok())
            .unwrap_or(0)
    };
    let learned = known("frames, ", " tiles known");
    assert!(learned > 0, "{stdout}");
    assert_eq!(known("model saved and loaded: ", " tiles"), learned, "{stdout}");
    // A team-message part through the C ABI: sealed, opened by a teammate, a
    // changed byte refused as forged.
    assert!(
        stdout.contains(
            "team part: 32 bytes, player 2 at (-2.50, 1.25), ball (1.50, -0.50), confidence 0.90, in doubt 1"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("changed part: status 6"), "{stdout}");
    assert!(stdout.contains("MAC does not match"), "{stdout}");
}

#[test]
fn the_committed_header_is_what_cbindgen_generates_from_the_code() {
    let generated = include_str!(concat!(env!("OUT_DIR"), "/room_awareness.h"));
    let committed =
        std::fs::read_to_string(crate_dir().join("include/room_awareness.h")).expect("the header");
    assert!(
        generated == committed,
        "include/room_awareness.h is stale: copy {}/room_awareness.h over it",
        env!("OUT_DIR")
    );
}

#[test]
fn the_c_example_learns_a_view_and_flips_the_mirrored_pose_on_a_synthetic_frame() {
    let dir = temp_dir("synthetic");
    let program = compile("cc", &dir);
    run_and_check(&program, &dir, None);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_header_and_library_serve_a_cpp_program_too() {
    let dir = temp_dir("cpp");
    let program = compile("c++", &dir);
    run_and_check(&program, &dir, None);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_c_example_flips_the_mirrored_pose_on_a_real_nao_frame() {
    let frame = crate_dir().join("../../shared/data/htwk/image.yuv422");
    if !frame.exists() {
        eprintln!("skipped: {} is missing", frame.display());
        return;
    }
    let dir = temp_dir("htwk");
    let program = compile("cc", &dir);
    run_and_check(&program, &dir, Some(&frame));
    let _ = std::fs::remove_dir_all(&dir);
}
