//! The orbit camera and the pixel rays (docs/design.md, "Camera and light").

use glam::DVec3;
use tvr_error::{FileError, Result};

/// Elevation limit in degrees: the camera never reaches the poles, where
/// `f × up` vanishes.
pub const MAX_ELEVATION: f64 = 89.9;

/// The longest image side, pixels (a 16384² frame's buffers take about
/// 19 GiB).
pub const MAX_IMAGE_SIDE: usize = 16384;

/// The axis the orbit turns about and the view keeps up (`--up`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Up {
    /// `+x`.
    PosX,
    /// `−x`.
    NegX,
    /// `+y`: the design's original camera.
    #[default]
    PosY,
    /// `−y`.
    NegY,
    /// `+z` (the slice axis: superior in most CT and MRI volumes).
    PosZ,
    /// `−z`.
    NegZ,
}

impl Up {
    /// `+x`, `-x`, `+y`, `-y`, `+z` or `-z` (`x` alone is `+x`).
    pub fn parse(s: &str) -> std::result::Result<Up, String> {
        match s.trim() {
            "+x" | "x" => Ok(Up::PosX),
            "-x" => Ok(Up::NegX),
            "+y" | "y" => Ok(Up::PosY),
            "-y" => Ok(Up::NegY),
            "+z" | "z" => Ok(Up::PosZ),
            "-z" => Ok(Up::NegZ),
            w => Err(format!("expected +x, -x, +y, -y, +z or -z, found `{w}`")),
        }
    }

    /// The word for this axis, as [`Up::parse`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            Up::PosX => "+x",
            Up::NegX => "-x",
            Up::PosY => "+y",
            Up::NegY => "-y",
            Up::PosZ => "+z",
            Up::NegZ => "-z",
        }
    }

    /// The unit vector of this axis.
    pub fn vector(self) -> DVec3 {
        self.frame().1
    }

    /// The orbit's frame `(A, U, B)`: `U` the up axis, and `A`, `B` the
    /// axes that `x`, `z` are for `+y` up — the rotation taking `y` to `U`
    /// by a quarter or half turn about `x` (for `±z`) or `z` (for `±x`,
    /// `−y`), so `(A, U, B)` is right-handed.
    pub fn frame(self) -> (DVec3, DVec3, DVec3) {
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        match self {
            Up::PosY => (x, y, z),
            Up::NegY => (-x, -y, z),
            Up::PosZ => (x, z, -y),
            Up::NegZ => (x, -z, y),
            Up::PosX => (-y, x, z),
            Up::NegX => (y, -x, z),
        }
    }
}

/// An orbit camera around the origin, about the [`Up`] axis (`+y` by
/// default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Azimuth in degrees; 0 looks down `−z`.
    pub azimuth: f64,
    /// Elevation in degrees, within ±89.9.
    pub elevation: f64,
    /// Distance of the eye from the origin (any positive value).
    pub distance: f64,
    /// Vertical field of view in degrees.
    pub fov_y: f64,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The axis the orbit turns about and the view keeps up.
    pub up: Up,
    /// The axis toward the eye at `az = el = 0` (the orbit frame's `B`),
    /// when the volume's file sets it (its anterior); `None`, or an axis
    /// not perpendicular to `up`: [`Up::frame`]'s.
    pub front: Option<Up>,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            azimuth: 0.0,
            elevation: 0.0,
            distance: 2.5,
            fov_y: 30.0,
            width: 512,
            height: 512,
            up: Up::PosY,
            front: None,
        }
    }
}

/// The camera's orthonormal frame: forward `f`, right `r`, up `u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    /// Toward the origin: `f = −(cos el·sin az, sin el, cos el·cos az)`.
    pub f: DVec3,
    /// `r = normalize(f × U)`, `U` the up axis (`(0, 1, 0)` by default).
    pub r: DVec3,
    /// `u = r × f`.
    pub u: DVec3,
}

impl Camera {
    /// Unit vector from the origin toward the eye, in the up axis's frame
    /// `(A, U, B)` ([`Up::frame`]):
    /// `cos el·sin az·A + sin el·U + cos el·cos az·B` (for `+y` up,
    /// `(cos el·sin az, sin el, cos el·cos az)`; the frame's axes are unit
    /// vectors, so the sum is exactly the permuted, signed components).
    pub fn toward_eye(&self) -> DVec3 {
        let (az, el) = (self.azimuth.to_radians(), self.elevation.to_radians());
        let v = DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos());
        match (self.up, self.front) {
            (Up::PosY, None) => v,
            _ => {
                let (a, u, b) = self.orbit_frame();
                v.x * a + v.y * u + v.z * b
            }
        }
    }

    /// The orbit's frame `(A, U, B)`: [`Up::frame`], or with a `front`
    /// `B ⟂ U`, `(U × B, U, B)` (right-handed, so the screen's right at
    /// `az = el = 0` is `A`).
    pub fn orbit_frame(&self) -> (DVec3, DVec3, DVec3) {
        let (a, u, b) = self.up.frame();
        match self.front.map(Up::vector) {
            Some(f) if f.dot(u) == 0.0 => (u.cross(f), u, f),
            _ => (a, u, b),
        }
    }

    /// `eye = d · (cos el·sin az, sin el, cos el·cos az)`.
    pub fn eye(&self) -> DVec3 {
        self.distance * self.toward_eye()
    }

    /// The camera frame.
    pub fn basis(&self) -> Basis {
        let f = -self.toward_eye();
        let r = f.cross(self.up.frame().1).normalize();
        let u = r.cross(f);
        Basis { f, r, u }
    }

    /// `tan(fov_y / 2)`.
    pub fn tan_half_fov(&self) -> f64 {
        (0.5 * self.fov_y.to_radians()).tan()
    }

    /// The unit ray through the centre of pixel `(x, y)`, `y = 0` the top row:
    /// `normalize(f + a·r + b·u)` with
    /// `a = (2(x+½)/W − 1)·tan(fov/2)·W/H`, `b = (1 − 2(y+½)/H)·tan(fov/2)`.
    pub fn ray_dir(&self, basis: &Basis, x: usize, y: usize) -> DVec3 {
        let t = self.tan_half_fov();
        let (w, h) = (self.width as f64, self.height as f64);
        let a = (2.0 * (x as f64 + 0.5) / w - 1.0) * t * w / h;
        let b = (1.0 - 2.0 * (y as f64 + 0.5) / h) * t;
        (basis.f + a * basis.r + b * basis.u).normalize()
    }

    /// Row `y`'s rays before normalising: pixel `x` looks along
    /// `d0 + x·dx`, the `f + a·r + b·u` of [`Camera::ray_dir`] with `a`
    /// written as linear in `x`, `a = x·2t/H + t/H − t·W/H`.
    pub fn row_rays(&self, basis: &Basis, y: usize) -> (DVec3, DVec3) {
        let t = self.tan_half_fov();
        let (w, h) = (self.width as f64, self.height as f64);
        let b = (1.0 - 2.0 * (y as f64 + 0.5) / h) * t;
        (
            basis.f + (t / h - t * w / h) * basis.r + b * basis.u,
            (2.0 * t / h) * basis.r,
        )
    }

    /// Checks the camera: positive size and distance, elevation within
    /// ±89.9°, and `tan(fov_y/2)·√(1 + (W/H)²) < 1` so that every ray sees
    /// the slices in the same order.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(FileError::usage(format!(
                "--width {} --height {}: the image needs at least one pixel",
                self.width, self.height
            )));
        }
        for (flag, v) in [("--width", self.width), ("--height", self.height)] {
            if v > MAX_IMAGE_SIDE {
                return Err(FileError::usage(format!(
                    "{flag} {v}: an image side is at most {MAX_IMAGE_SIDE} pixels"
                )));
            }
        }
        if !(self.distance.is_finite() && self.distance > 0.0) {
            return Err(FileError::usage(format!(
                "--distance {}: must be a positive number",
                self.distance
            )));
        }
        if !self.azimuth.is_finite() || !self.elevation.is_finite() {
            return Err(FileError::usage("--azimuth/--elevation must be finite"));
        }
        if self.elevation.abs() > MAX_ELEVATION {
            return Err(FileError::usage(format!(
                "--elevation {}: must lie within ±{MAX_ELEVATION}°",
                self.elevation
            )));
        }
        if !(self.fov_y > 0.0 && self.fov_y < 180.0) {
            return Err(FileError::usage(format!(
                "--fov {}: must lie in (0, 180) degrees",
                self.fov_y
            )));
        }
        let aspect = self.width as f64 / self.height as f64;
        let spread = self.tan_half_fov() * (1.0 + aspect * aspect).sqrt();
        if spread >= 1.0 {
            return Err(FileError::usage(format!(
                "--fov {} with --width {} --height {}: tan(fov/2)·√(1 + (W/H)²) = {spread:.3} \
                 must be below 1 (rays further than 45° off the view axis would see the slices out of order); \
                 lower --fov or make the image less wide",
                self.fov_y, self.width, self.height
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_camera_looks_down_minus_z() {
        let c = Camera::default();
        let b = c.basis();
        assert!((b.f - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-15);
        assert!((b.r - DVec3::X).length() < 1e-15);
        assert!((b.u - DVec3::Y).length() < 1e-15);
        assert!((c.eye() - DVec3::new(0.0, 0.0, 2.5)).length() < 1e-15);
        // Top-left pixel looks up and to the left.
        let d = c.ray_dir(&b, 0, 0);
        assert!(d.x < 0.0 && d.y > 0.0 && d.z < 0.0);
    }

    #[test]
    fn row_rays_are_the_pixel_rays_unnormalised() {
        let c = Camera {
            azimuth: 37.0,
            elevation: -21.0,
            width: 61,
            height: 23,
            ..Camera::default()
        };
        let b = c.basis();
        for y in [0, 7, 22] {
            let (d0, dx) = c.row_rays(&b, y);
            for x in [0, 30, 60] {
                let d = (d0 + x as f64 * dx).normalize();
                assert!(
                    (d - c.ray_dir(&b, x, y)).length() < 1e-15,
                    "pixel ({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn wide_fov_is_refused_naming_the_flags() {
        let c = Camera {
            fov_y: 90.0,
            ..Camera::default()
        };
        let e = c.validate().unwrap_err();
        assert!(e.message.contains("--fov 90"), "{}", e.message);
        assert!(Camera::default().validate().is_ok());
    }
}
