//! `hoipage render --overlay`: the fit drawn over the video through the video camera. The
//! synthetic video (`synth --video`) is shaded from the same scene, so the ground truth drawn
//! over it must cover exactly the pixels its people and objects cover; and a golden image.

mod common;

use common::{arg, hoipage};
use std::path::{Path, PathBuf};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/render/suitcase-carry-overlay-24.png")
}

#[test]
fn the_truth_drawn_over_the_video_covers_its_people_and_objects() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    let (_, err, code) = hoipage(&[
        "synth",
        "suitcase-carry",
        "-o",
        arg(&b),
        "--raw",
        "--video",
        "--clean",
    ]);
    assert_eq!(code, 0, "{err}");
    let out = tmp.path().join("r");
    let (_, err, code) = hoipage(&[
        "render",
        arg(&b),
        "--overlay",
        "--ground-truth",
        "--frames",
        "0,24",
        "-o",
        arg(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let got = image::open(out.join("overlay/frame_00024.png"))
        .unwrap()
        .to_rgb8();
    let video = image::open(b.join("video/frame_00024.png"))
        .unwrap()
        .to_rgb8();
    let labels = image::open(b.join("masks/labels_00024.png"))
        .unwrap()
        .to_luma8();
    assert_eq!(got.dimensions(), video.dimensions());
    assert!(out.join("overlay/frame_00000.png").exists());
    // Drawn pixels (where the overlay is not the video) against the label mask's people and
    // objects: the video camera's projection is the synthetic camera's.
    let (mut both, mut either) = (0usize, 0usize);
    for (x, y, p) in got.enumerate_pixels() {
        let drawn = p.0 != video.get_pixel(x, y).0;
        let seen = labels.get_pixel(x, y).0[0] != 0;
        both += usize::from(drawn && seen);
        either += usize::from(drawn || seen);
    }
    let iou = both as f64 / either.max(1) as f64;
    assert!(either > 2000, "only {either} pixels of people and objects");
    eprintln!("drawn against seen: IoU {iou:.4} over {either} pixels");
    assert!(iou > 0.95, "drawn and seen pixels overlap by IoU {iou:.3}");

    common::assert_like_golden(&image::DynamicImage::from(got).to_rgba8(), &golden());
}

#[test]
fn an_overlay_needs_video_frames_of_the_bundles_size() {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    let (_, err, code) = hoipage(&["synth", "stool-sit", "-o", arg(&b), "--clean"]);
    assert_eq!(code, 0, "{err}");
    let out = tmp.path().join("r");
    let overlay = || {
        hoipage(&[
            "render",
            arg(&b),
            "--overlay",
            "--ground-truth",
            "--frames",
            "0",
            "-o",
            arg(&out),
        ])
    };
    let (_, err, code) = overlay();
    assert_ne!(code, 0);
    assert!(err.contains("no video frames"), "{err}");
    assert!(!out.exists());
    // A frame of the wrong size is refused naming it.
    let path = b.join("scene.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["video"] = serde_json::json!({"frames": "video/{frame:03}.png"});
    std::fs::write(&path, m.to_string()).unwrap();
    std::fs::create_dir_all(b.join("video")).unwrap();
    image::RgbImage::new(32, 24)
        .save(b.join("video/000.png"))
        .unwrap();
    let (_, err, code) = overlay();
    assert_ne!(code, 0);
    assert!(err.contains("000.png") && err.contains("32×24"), "{err}");
    assert!(!out.exists());
}
