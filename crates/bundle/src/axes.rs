//! World-axes conventions (docs/bundle.md §1): which way each world axis points in the image,
//! checked right-handed at load, and the rotation into hoipage's internal OpenCV frame.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// A bundle's declared world axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxesSpec {
    /// `"opencv"` or `"opengl"`.
    Named(String),
    /// `{"x": "right", "y": "down", "z": "forward"}`.
    Explicit {
        /// Direction of +x.
        x: String,
        /// Direction of +y.
        y: String,
        /// Direction of +z.
        z: String,
    },
}

impl Default for AxesSpec {
    fn default() -> Self {
        AxesSpec::Named("opencv".into())
    }
}

/// The checked conversion: `internal = to_internal · declared`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes {
    /// Rotation from declared world coordinates to internal OpenCV coordinates.
    pub to_internal: DMat3,
}

/// A direction word as an OpenCV vector (x right, y down, z forward).
fn direction(word: &str) -> Option<DVec3> {
    Some(match word {
        "right" => DVec3::X,
        "left" => -DVec3::X,
        "down" => DVec3::Y,
        "up" => -DVec3::Y,
        "forward" => DVec3::Z,
        "backward" | "back" => -DVec3::Z,
        _ => return None,
    })
}

impl Axes {
    /// hoipage's internal frame.
    pub const OPENCV: Axes = Axes {
        to_internal: DMat3::IDENTITY,
    };

    /// Checks a declaration; the error says what was expected.
    pub fn from_spec(spec: &AxesSpec) -> Result<Axes, String> {
        let (x, y, z) = match spec {
            AxesSpec::Named(n) => match n.as_str() {
                "opencv" => ("right", "down", "forward"),
                "opengl" => ("right", "up", "backward"),
                other => {
                    return Err(format!(
                        "unknown axes convention {other:?}; expected \"opencv\", \"opengl\" or {{\"x\": …, \"y\": …, \"z\": …}}"
                    ));
                }
            },
            AxesSpec::Explicit { x, y, z } => (x.as_str(), y.as_str(), z.as_str()),
        };
        let word = |w: &str| {
            direction(w).ok_or_else(|| format!("unknown direction {w:?}; expected one of right, left, up, down, forward, backward"))
        };
        let m = DMat3::from_cols(word(x)?, word(y)?, word(z)?);
        let det = m.determinant();
        if (det - 1.0).abs() > 1e-9 {
            return Err(if det.abs() < 0.5 {
                format!(
                    "axes x={x:?}, y={y:?}, z={z:?} are not perpendicular (two name the same line)"
                )
            } else {
                format!(
                    "axes x={x:?}, y={y:?}, z={z:?} form a left-handed frame; hoipage needs x × y = z"
                )
            });
        }
        Ok(Axes { to_internal: m })
    }

    /// A declared point or direction in internal coordinates.
    pub fn point_in(&self, v: DVec3) -> DVec3 {
        self.to_internal * v
    }

    /// An internal point or direction in declared coordinates.
    pub fn point_out(&self, v: DVec3) -> DVec3 {
        self.to_internal.transpose() * v
    }

    /// A world-from-object rotation, declared → internal.
    pub fn rotation_in(&self, r: DMat3) -> DMat3 {
        self.to_internal * r
    }

    /// A world-from-object rotation, internal → declared.
    pub fn rotation_out(&self, r: DMat3) -> DMat3 {
        self.to_internal.transpose() * r
    }
}

/// Parses an object's up axis, `+x −x +y −y +z −z` (ASCII `-` too).
pub fn parse_up(s: &str) -> Option<DVec3> {
    let s = s.replace('−', "-");
    Some(match s.trim() {
        "+x" | "x" => DVec3::X,
        "-x" => -DVec3::X,
        "+y" | "y" => DVec3::Y,
        "-y" => -DVec3::Y,
        "+z" | "z" => DVec3::Z,
        "-z" => -DVec3::Z,
        _ => return None,
    })
}

/// An object's forward axis (its front) when its entry names none, by its up axis: `+y` up →
/// `+z` (glTF's and OBJ's front, towards an OpenGL camera); `−y` up → `−z` (a mesh in OpenCV
/// axes facing the camera); `+z` up → `−y` (Blender's and most CAD tools' front view); `−z` up →
/// `+y`; `+x` up → `+z`; `−x` up → `−z`.
pub fn default_forward(up: DVec3) -> DVec3 {
    if up.z > 0.5 {
        -DVec3::Y
    } else if up.z < -0.5 {
        DVec3::Y
    } else if up.x + up.y > 0.0 {
        DVec3::Z
    } else {
        -DVec3::Z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_forward_is_perpendicular_to_every_up() {
        for up in [
            DVec3::X,
            -DVec3::X,
            DVec3::Y,
            -DVec3::Y,
            DVec3::Z,
            -DVec3::Z,
        ] {
            assert_eq!(default_forward(up).dot(up), 0.0, "{up}");
        }
        assert_eq!(default_forward(DVec3::Y), DVec3::Z);
        assert_eq!(default_forward(-DVec3::Y), -DVec3::Z);
        assert_eq!(default_forward(DVec3::Z), -DVec3::Y);
        assert_eq!(default_forward(-DVec3::Z), DVec3::Y);
    }

    #[test]
    fn named_and_explicit_conventions() {
        assert_eq!(Axes::from_spec(&AxesSpec::default()).unwrap(), Axes::OPENCV);
        let gl = Axes::from_spec(&AxesSpec::Named("opengl".into())).unwrap();
        assert_eq!(gl.point_in(DVec3::Y), -DVec3::Y);
        assert_eq!(gl.point_in(DVec3::Z), -DVec3::Z);
        assert_eq!(
            gl.point_out(gl.point_in(DVec3::new(1.0, 2.0, 3.0))),
            DVec3::new(1.0, 2.0, 3.0)
        );
        let e = |x: &str, y: &str, z: &str| {
            Axes::from_spec(&AxesSpec::Explicit {
                x: x.into(),
                y: y.into(),
                z: z.into(),
            })
        };
        assert!(e("right", "down", "forward").is_ok());
        assert!(
            e("right", "up", "forward")
                .unwrap_err()
                .contains("left-handed")
        );
        assert!(
            e("right", "left", "up")
                .unwrap_err()
                .contains("perpendicular")
        );
        assert!(
            e("east", "down", "forward")
                .unwrap_err()
                .contains("unknown direction")
        );
        assert!(
            Axes::from_spec(&AxesSpec::Named("z-up".into()))
                .unwrap_err()
                .contains("unknown axes")
        );
        assert_eq!(parse_up("−y"), Some(-DVec3::Y));
        assert_eq!(parse_up("up"), None);
    }
}
