//! Reading one frame's raw inputs: point maps (`.npy`), depth maps (16-bit PNG or `.npy`), masks
//! and label masks (PNG). Every error names the file and the frame.

use crate::LiftError;
use bundle::npy::read_npy;
use geom::PinholeCamera;
use glam::DVec3;
use std::path::Path;

pub use bundle::check::frame_path;

/// Decodes an image file (a regular file only; the decoder's memory limits apply).
fn open_image(path: &Path, frame: usize) -> Result<image::DynamicImage, LiftError> {
    let bytes = geom::file::read(path)
        .map_err(|e| LiftError::frame(path, frame, format!("cannot read: {e}")))?;
    image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| LiftError::frame(path, frame, format!("cannot read: {e}")))?
        .decode()
        .map_err(|e| LiftError::frame(path, frame, format!("cannot decode: {e}")))
}

/// A frame's 3D geometry: one camera-frame point per pixel (OpenCV axes), `None` where invalid.
#[derive(Debug, Clone)]
pub struct FrameGeometry {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major points.
    pub points: Vec<Option<DVec3>>,
}

fn check_size(
    path: &Path,
    frame: usize,
    got: [usize; 2],
    want: [usize; 2],
) -> Result<(), LiftError> {
    if got != want {
        return Err(LiftError::frame(
            path,
            frame,
            format!(
                "is {}×{} pixels; expected the bundle's image_size {}×{}",
                got[0], got[1], want[0], want[1]
            ),
        ));
    }
    Ok(())
}

/// Reads a MoGe-style (H,W,3) float point map; non-finite entries or z ≤ 0 are invalid.
pub fn read_point_map(
    path: &Path,
    frame: usize,
    size: [usize; 2],
) -> Result<FrameGeometry, LiftError> {
    let a = read_npy(path).map_err(|e| LiftError::frame(path, frame, e.message))?;
    if a.shape.len() != 3 || a.shape[2] != 3 {
        return Err(LiftError::frame(
            path,
            frame,
            format!("has shape {:?}; expected (H, W, 3) points", a.shape),
        ));
    }
    if !a.dtype.is_float() {
        return Err(LiftError::frame(
            path,
            frame,
            format!("has dtype {}; expected float", a.dtype.name()),
        ));
    }
    check_size(path, frame, [a.shape[1], a.shape[0]], size)?;
    let v = a.to_f64();
    let points = v
        .chunks_exact(3)
        .map(|p| {
            let q = DVec3::new(p[0], p[1], p[2]);
            (q.is_finite() && q.z > 0.0).then_some(q)
        })
        .collect();
    Ok(FrameGeometry {
        width: size[0],
        height: size[1],
        points,
    })
}

/// Reads a depth map (`png16_mm` or `npy_m`) and back-projects it with the frame's camera.
pub fn read_depth(
    path: &Path,
    frame: usize,
    format: &str,
    size: [usize; 2],
    camera: &PinholeCamera,
) -> Result<FrameGeometry, LiftError> {
    let (w, h) = (size[0], size[1]);
    let depth: Vec<f64> = match format {
        "png16_mm" => {
            let img = open_image(path, frame)?;
            let image::DynamicImage::ImageLuma16(g) = img else {
                return Err(LiftError::frame(
                    path,
                    frame,
                    format!(
                        "is {:?}; expected a 16-bit grey PNG (millimetres)",
                        img.color()
                    ),
                ));
            };
            check_size(path, frame, [g.width() as usize, g.height() as usize], size)?;
            g.into_raw()
                .iter()
                .map(|&d| if d == 0 { f64::NAN } else { d as f64 * 1e-3 })
                .collect()
        }
        "npy_m" => {
            let a = read_npy(path).map_err(|e| LiftError::frame(path, frame, e.message))?;
            if a.shape.len() != 2 || !a.dtype.is_float() {
                return Err(LiftError::frame(
                    path,
                    frame,
                    format!(
                        "has shape {:?} and dtype {}; expected (H, W) float metres",
                        a.shape,
                        a.dtype.name()
                    ),
                ));
            }
            check_size(path, frame, [a.shape[1], a.shape[0]], size)?;
            a.to_f64()
        }
        other => {
            return Err(LiftError::frame(
                path,
                frame,
                format!("depth format {other:?}; expected \"png16_mm\" or \"npy_m\""),
            ));
        }
    };
    let points = depth
        .iter()
        .enumerate()
        .map(|(i, &z)| {
            (z.is_finite() && z > 0.0)
                .then(|| camera.back_project((i % w) as f64, (i / w) as f64, z))
        })
        .collect();
    Ok(FrameGeometry {
        width: w,
        height: h,
        points,
    })
}

/// A PNG of `size` as per-pixel values: the grey value, or for colour images the largest colour
/// channel (alpha is ignored). `grey_only` refuses colour images (label masks must be grey).
/// `Ok(None)` when the file does not exist (no detection in this frame).
pub fn read_values(
    path: &Path,
    frame: usize,
    size: [usize; 2],
    grey_only: bool,
) -> Result<Option<Vec<u16>>, LiftError> {
    if !path.exists() {
        return Ok(None);
    }
    let img = open_image(path, frame)?;
    check_size(
        path,
        frame,
        [img.width() as usize, img.height() as usize],
        size,
    )?;
    let values = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(u16::from).collect(),
        image::DynamicImage::ImageLuma16(g) => g.into_raw(),
        other if grey_only => {
            return Err(LiftError::frame(
                path,
                frame,
                format!(
                    "is {:?}; expected an 8- or 16-bit grey label PNG",
                    other.color()
                ),
            ));
        }
        other => other
            .to_rgba16()
            .pixels()
            .map(|p| p.0[0].max(p.0[1]).max(p.0[2]))
            .collect(),
    };
    Ok(Some(values))
}

/// A binary mask: non-zero pixels. `Ok(None)` when the file is missing.
pub fn read_mask(
    path: &Path,
    frame: usize,
    size: [usize; 2],
) -> Result<Option<Vec<bool>>, LiftError> {
    Ok(read_values(path, frame, size, false)?.map(|v| v.into_iter().map(|x| x != 0).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_templates_take_plain_and_zero_padded_numbers() {
        let d = Path::new("b");
        assert_eq!(
            frame_path(d, "f/pmap_{frame:05}.npy", 7),
            Path::new("b/f/pmap_00007.npy")
        );
        assert_eq!(
            frame_path(d, "m_{frame}.png", 123),
            Path::new("b/m_123.png")
        );
        assert_eq!(
            frame_path(d, "{frame:03}/{frame}.png", 4),
            Path::new("b/004/4.png")
        );
        assert_eq!(
            frame_path(d, "no_number.png", 4),
            Path::new("b/no_number.png")
        );
        assert_eq!(
            frame_path(d, "odd_{frame:x}.png", 4),
            Path::new("b/odd_{frame:x}.png")
        );
        // A padding no formatter can hold (it panicked at 65536) stays text; the manifest
        // check refuses such templates before any frame is read.
        assert_eq!(
            frame_path(d, "p_{frame:065536}.npy", 4),
            Path::new("b/p_{frame:065536}.npy")
        );
        assert_eq!(
            frame_path(d, "p_{frame:05d}.npy", 4),
            Path::new("b/p_00004.npy")
        );
    }
}

#[cfg(test)]
mod png_tests {
    use super::*;
    use image::ImageEncoder;
    use proptest::prelude::*;

    fn write_png(path: &Path, bytes: &[u8], w: u32, h: u32, colour: image::ExtendedColorType) {
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(bytes, w, h, colour)
            .unwrap();
        std::fs::write(path, out).unwrap();
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Masks read back as written, whatever their bit depth and colour type: a pixel is in
        /// the mask when any colour channel is non-zero (alpha is ignored).
        #[test]
        fn masks_read_back_in_every_png_flavour(w in 1u32..9, h in 1u32..7, bits in proptest::collection::vec(any::<bool>(), 63), kind in 0usize..4) {
            let n = (w * h) as usize;
            let bits = &bits[..n];
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("m.png");
            let on = |b: bool, v: u8| if b { v } else { 0 };
            match kind {
                0 => write_png(&p, &bits.iter().map(|&b| on(b, 255)).collect::<Vec<_>>(), w, h, image::ExtendedColorType::L8),
                1 => {
                    let v: Vec<u8> = bits.iter().flat_map(|&b| (if b { 1u16 } else { 0 }).to_ne_bytes()).collect();
                    write_png(&p, &v, w, h, image::ExtendedColorType::L16)
                }
                2 => write_png(&p, &bits.iter().flat_map(|&b| [0, on(b, 7), 0]).collect::<Vec<_>>(), w, h, image::ExtendedColorType::Rgb8),
                _ => write_png(&p, &bits.iter().flat_map(|&b| [on(b, 200), 0, 0, 255]).collect::<Vec<_>>(), w, h, image::ExtendedColorType::Rgba8),
            }
            let got = read_mask(&p, 3, [w as usize, h as usize]).unwrap().unwrap();
            prop_assert_eq!(&got[..], bits);
            // any other size is an error naming the file and the frame
            let e = read_mask(&p, 3, [w as usize + 1, h as usize]).unwrap_err();
            prop_assert_eq!(e.frame, Some(3));
            prop_assert!(e.message.contains("image_size"));
        }

        /// 16-bit millimetre depth back-projects to the camera ray at the stored depth; 0 is
        /// invalid.
        #[test]
        fn millimetre_depth_round_trips(depths in proptest::collection::vec(0u16..10_000, 12)) {
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("d.png");
            let bytes: Vec<u8> = depths.iter().flat_map(|d| d.to_ne_bytes()).collect();
            write_png(&p, &bytes, 4, 3, image::ExtendedColorType::L16);
            let cam = PinholeCamera { fx: 50.0, fy: 40.0, cx: 1.5, cy: 1.0 };
            let g = read_depth(&p, 0, "png16_mm", [4, 3], &cam).unwrap();
            for (i, (d, pt)) in depths.iter().zip(&g.points).enumerate() {
                match pt {
                    None => prop_assert_eq!(*d, 0),
                    Some(q) => {
                        prop_assert!((q.z - *d as f64 / 1000.0).abs() < 1e-12);
                        let uv = cam.project(*q).unwrap();
                        prop_assert!((uv.x - (i % 4) as f64).abs() < 1e-9 && (uv.y - (i / 4) as f64).abs() < 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn a_missing_mask_file_is_no_detection_and_label_masks_must_be_grey() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            read_mask(&dir.path().join("none.png"), 0, [2, 2]).unwrap(),
            None
        );
        let p = dir.path().join("rgb.png");
        write_png(&p, &[0u8; 12], 2, 2, image::ExtendedColorType::Rgb8);
        let e = read_values(&p, 5, [2, 2], true).unwrap_err();
        assert!(
            e.message.contains("grey label PNG") && e.frame == Some(5),
            "{e}"
        );
    }
}
