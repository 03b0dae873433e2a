//! The viewer: a golden image of a fixed scene rendered headless (lavapipe or any GPU), and the
//! window starting under Xvfb, drawing frames, taking a screenshot and closing by itself.

mod common;

use common::{arg, hoipage, run};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A small fixed scene: the stool scene's ground truth, clean observations.
fn scene(dir: &Path) -> PathBuf {
    let d = dir.join("stool");
    run(&["synth", "stool-sit", "-o", arg(&d), "--clean"]);
    d
}

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/render/stool-sit-frame30.png")
}

#[test]
fn a_fixed_scene_renders_like_its_golden_image() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scene(tmp.path());
    let out = tmp.path().join("frames");
    let (_, err, code) = hoipage(&[
        "render",
        s.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--ground-truth",
        "--size",
        "320x240",
        "--frames",
        "30",
        "--views",
        "2",
        "--gif",
    ]);
    assert_eq!(code, 0, "{err}");
    let got = image::open(out.join("view_0/frame_00030.png"))
        .unwrap()
        .to_rgba8();
    assert!(out.join("view_1/frame_00030.png").exists() && out.join("view_0.gif").exists());
    let want = common::assert_like_golden(&got, &golden());
    let total = (got.width() * got.height()) as usize;
    // The image is not blank: the scene covers a good part of it with several colours.
    let background = want.get_pixel(0, 0);
    let covered = got.pixels().filter(|p| *p != background).count();
    assert!(covered * 20 > total, "only {covered} pixels drawn");
}

/// Needs `xvfb-run` (installed by .ci/run); the window draws frames on the software Vulkan
/// adapter and closes itself.
#[test]
fn the_window_starts_under_xvfb_draws_and_closes_by_itself() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scene(tmp.path());
    let shot = tmp.path().join("shot.png");
    let (err, img) = window(&[s.to_str().unwrap(), "--play"], 30, &shot);
    assert!(
        err.contains("frames drawn, closing") && err.contains("rendering on"),
        "{err}"
    );
    assert!(
        img.width() >= 900 && img.height() >= 500,
        "{}x{}",
        img.width(),
        img.height()
    );
    let first = *img.get_pixel(img.width() / 3, img.height() / 2);
    let distinct = img.pixels().filter(|p| **p != first).count();
    assert!(
        distinct > (img.width() * img.height() / 10) as usize,
        "the screenshot is nearly uniform"
    );
}

/// Through the video camera (`view --video`), the window shows the bundle's video frame with
/// the scene drawn over it: the synthetic video's sky and floor colours fill most of the picture.
#[test]
fn the_window_shows_the_fit_over_the_video_through_the_video_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    run(&[
        "synth",
        "suitcase-carry",
        "-o",
        arg(&b),
        "--video",
        "--clean",
    ]);
    let shot = tmp.path().join("shot.png");
    let (_, img) = window(&[b.to_str().unwrap(), "--video"], 10, &shot);
    // The video's sky (158, 189, 219) is in the top of the picture, its checkerboard floor in
    // the bottom; the viewer's own background is neither.
    let video = image::open(b.join("video/frame_00000.png"))
        .unwrap()
        .to_rgb8();
    let sky = video.get_pixel(5, 5).0;
    let near = |p: &image::Rgba<u8>, c: [u8; 3]| (0..3).all(|i| p.0[i].abs_diff(c[i]) <= 3);
    let skyish = img.pixels().filter(|p| near(p, sky)).count();
    let total = (img.width() * img.height()) as usize;
    assert!(
        skyish * 8 > total,
        "only {skyish} of {total} pixels show the video's sky"
    );
}

/// Runs `hoipage view ARGS --size 960x540 --exit-after-frames N --screenshot SHOT` under Xvfb;
/// returns its stderr and the screenshot.
fn window(args: &[&str], frames: u32, shot: &Path) -> (String, image::RgbaImage) {
    let runtime = std::env::temp_dir().join("hoipage-xdg");
    let _ = std::fs::create_dir_all(&runtime);
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_hoipage"))
        .arg("view")
        .args(args)
        .args([
            "--size",
            "960x540",
            "--exit-after-frames",
            &frames.to_string(),
        ])
        .arg("--screenshot")
        .arg(shot)
        .env("XDG_RUNTIME_DIR", &runtime)
        .output()
        .expect("xvfb-run is installed (apt-get install xvfb)");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    let img = image::open(shot).expect("a screenshot").to_rgba8();
    (err, img)
}
