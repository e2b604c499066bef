//! What a file says about where its voxel axes point (docs/design.md,
//! "Orientation"): the direction of each voxel axis in the file's space —
//! patient space (RAS for NIfTI, LPS for MetaImage, NRRD's `space`), or a
//! plain world frame without anatomy (VTI's `Direction`) — snapped to the
//! nearest axes, with the mirror and the obliquity that snapping found.

/// The space a file's directions are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    /// Patient space, `+x` right, `+y` anterior, `+z` superior (NIfTI,
    /// NRRD `right-anterior-superior`).
    Ras,
    /// Patient space, `+x` left, `+y` posterior, `+z` superior (DICOM,
    /// ITK/MetaImage, NRRD `left-posterior-superior`).
    Lps,
    /// A world frame with no anatomy (VTK image data's `Direction`): `+y`
    /// is up and `+z` toward the viewer, as VTK's and ParaView's default
    /// camera has them.
    World,
}

impl Space {
    /// `RAS`, `LPS` or `world`.
    pub fn name(self) -> &'static str {
        match self {
            Space::Ras => "RAS",
            Space::Lps => "LPS",
            Space::World => "world",
        }
    }

    /// The letter of the patient direction `+axis` (`sign > 0`) or
    /// `−axis` points to, or `x`/`y`/`z` with a sign for [`Space::World`].
    fn letter(self, axis: usize, sign: f64) -> &'static str {
        let pos = sign > 0.0;
        match (self, axis, pos) {
            (Space::Ras, 0, true) | (Space::Lps, 0, false) => "R",
            (Space::Ras, 0, false) | (Space::Lps, 0, true) => "L",
            (Space::Ras, 1, true) | (Space::Lps, 1, false) => "A",
            (Space::Ras, 1, false) | (Space::Lps, 1, true) => "P",
            (Space::Ras | Space::Lps, _, true) => "S",
            (Space::Ras | Space::Lps, _, false) => "I",
            (Space::World, 0, true) => "+x",
            (Space::World, 0, false) => "-x",
            (Space::World, 1, true) => "+y",
            (Space::World, 1, false) => "-y",
            (Space::World, _, true) => "+z",
            (Space::World, _, false) => "-z",
        }
    }
}

/// A file's orientation: the direction, in [`Space`], of each voxel axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orientation {
    /// The space of the directions.
    pub space: Space,
    /// The direction of voxel axis `i`, `j`, `k` (any non-zero length).
    pub axes: [[f64; 3]; 3],
    /// Where it was read (`sform`, `space directions`, …), for messages.
    pub source: &'static str,
}

/// A signed voxel axis: `axis` 0, 1, 2 (x, y, z) and `sign` ±1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedAxis {
    /// 0, 1 or 2.
    pub axis: usize,
    /// +1 or −1.
    pub sign: f64,
}

impl SignedAxis {
    /// `+x`, `-y`, …
    pub fn name(self) -> String {
        format!(
            "{}{}",
            if self.sign > 0.0 { '+' } else { '-' },
            ["x", "y", "z"][self.axis]
        )
    }
}

/// An [`Orientation`] snapped to the nearest axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapped {
    /// The space.
    pub space: Space,
    /// For each voxel axis, the space axis it is snapped to and the sign.
    pub to_space: [SignedAxis; 3],
    /// The largest angle between a voxel axis and its snapped axis,
    /// degrees (0 for an axis-aligned file).
    pub oblique_deg: f64,
    /// The snapped map from voxel axes to the (right-handed) space has
    /// determinant −1: the data are stored mirrored.
    pub mirrored: bool,
    /// Where the directions were read.
    pub source: &'static str,
}

impl Orientation {
    /// The snapped orientation, or `None` when an axis has no finite
    /// non-zero direction. Of the six ways to match voxel axes to space
    /// axes, the one with the largest sum of `|cos|` is taken.
    pub fn snap(&self) -> Option<Snapped> {
        let mut unit = [[0.0; 3]; 3];
        for (u, a) in unit.iter_mut().zip(&self.axes) {
            let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !(n.is_finite() && n > 0.0) {
                return None;
            }
            *u = a.map(|x| x / n);
        }
        const PERMS: [[usize; 3]; 6] = [
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ];
        let score = |p: &[usize; 3]| (0..3).map(|a| unit[a][p[a]].abs()).sum::<f64>();
        let best = PERMS
            .iter()
            .max_by(|p, q| score(p).total_cmp(&score(q)))
            .expect("six permutations");
        let to_space: [SignedAxis; 3] = std::array::from_fn(|a| SignedAxis {
            axis: best[a],
            sign: if unit[a][best[a]] < 0.0 { -1.0 } else { 1.0 },
        });
        let oblique_deg = (0..3)
            .map(|a| unit[a][best[a]].abs().min(1.0).acos().to_degrees())
            .fold(0.0, f64::max);
        // The determinant of a signed permutation: the product of the signs
        // times the permutation's parity.
        let inversions = (0..3)
            .flat_map(|i| (i + 1..3).map(move |j| (i, j)))
            .filter(|&(i, j)| best[i] > best[j])
            .count();
        let parity = if inversions % 2 == 0 { 1.0 } else { -1.0 };
        let det = parity * to_space.iter().map(|s| s.sign).product::<f64>();
        Some(Snapped {
            space: self.space,
            to_space,
            oblique_deg,
            mirrored: det < 0.0,
            source: self.source,
        })
    }
}

impl Snapped {
    /// The voxel axis snapped to space axis `axis`, with the sign that
    /// points it along `+axis`.
    fn voxel_axis_along(&self, axis: usize, sign: f64) -> SignedAxis {
        let a = (0..3)
            .find(|&a| self.to_space[a].axis == axis)
            .expect("a permutation");
        SignedAxis {
            axis: a,
            sign: self.to_space[a].sign * sign,
        }
    }

    /// The voxel axis pointing up: superior, or world `+y` for
    /// [`Space::World`].
    pub fn up(&self) -> SignedAxis {
        match self.space {
            Space::Ras | Space::Lps => self.voxel_axis_along(2, 1.0),
            Space::World => self.voxel_axis_along(1, 1.0),
        }
    }

    /// The voxel axis toward the camera at the default view: anterior (the
    /// face), or world `+z` for [`Space::World`].
    pub fn front(&self) -> SignedAxis {
        match self.space {
            Space::Ras => self.voxel_axis_along(1, 1.0),
            Space::Lps => self.voxel_axis_along(1, -1.0),
            Space::World => self.voxel_axis_along(2, 1.0),
        }
    }

    /// The voxel axis that, mirrored, undoes [`Snapped::mirrored`]: the
    /// one snapped to the space's `x` (left–right), so that up and front
    /// keep their voxel axes.
    pub fn mirror_axis(&self) -> usize {
        self.voxel_axis_along(0, 1.0).axis
    }

    /// Where the voxel axes point, one code a voxel axis: `LPS`, `RAS`,
    /// `PIR`, … (nibabel's axis codes), or `+x+y+z` for a world frame.
    pub fn code(&self) -> String {
        self.to_space
            .iter()
            .map(|s| self.space.letter(s.axis, s.sign))
            .collect()
    }

    /// One line for `tvr info`: the codes, the space, where they came
    /// from, and the snapping and mirror when there are any.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "{} ({} space, from {})",
            self.code(),
            self.space.name(),
            self.source
        );
        if self.oblique_deg > 0.01 {
            s += &format!(
                "; oblique by {:.1}°, snapped to the nearest axes",
                self.oblique_deg
            );
        }
        if self.mirrored {
            s += &format!(
                "; mirrored (a left-handed frame): rendered with voxel axis {} reversed",
                ["x", "y", "z"][self.mirror_axis()]
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(space: Space, axes: [[f64; 3]; 3]) -> Snapped {
        Orientation {
            space,
            axes,
            source: "test",
        }
        .snap()
        .unwrap()
    }

    const I: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    #[test]
    fn identity_frames_give_superior_up_and_anterior_front() {
        let ras = snap(Space::Ras, I);
        assert_eq!((ras.code().as_str(), ras.mirrored), ("RAS", false));
        assert_eq!(
            (ras.up().name(), ras.front().name()),
            ("+z".into(), "+y".into())
        );
        let lps = snap(Space::Lps, I);
        assert_eq!(lps.code(), "LPS");
        assert_eq!(
            (lps.up().name(), lps.front().name()),
            ("+z".into(), "-y".into())
        );
        let w = snap(Space::World, I);
        assert_eq!(
            (w.up().name(), w.front().name()),
            ("+y".into(), "+z".into())
        );
    }

    #[test]
    fn a_coronal_stack_puts_superior_on_y() {
        // Voxel j runs inferior (toward −S), voxel k anterior: RAS codes RIA.
        let s = snap(
            Space::Ras,
            [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        );
        assert_eq!(s.code(), "RIA");
        assert_eq!(
            (s.up().name(), s.front().name()),
            ("-y".into(), "+z".into())
        );
        assert!(!s.mirrored);
    }

    #[test]
    fn one_reversed_axis_is_a_mirror_two_are_a_rotation() {
        let m = snap(
            Space::Lps,
            [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        );
        assert!(m.mirrored);
        assert_eq!((m.code().as_str(), m.mirror_axis()), ("RPS", 0));
        let r = snap(
            Space::Lps,
            [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
        );
        assert!(!r.mirrored);
        assert_eq!(r.code(), "RAS");
        // A swap of two axes is a mirror too.
        let sw = snap(
            Space::Ras,
            [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        );
        assert!(sw.mirrored);
        assert_eq!(sw.mirror_axis(), 1);
    }

    #[test]
    fn an_oblique_frame_snaps_and_says_by_how_much() {
        let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let o = snap(Space::Ras, [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 2.5]]);
        assert_eq!(o.code(), "RAS");
        assert!((o.oblique_deg - 20.0).abs() < 1e-9, "{}", o.oblique_deg);
        assert!(o.describe().contains("oblique by 20.0°"));
        assert!(Orientation {
            space: Space::Ras,
            axes: [[0.0; 3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            source: "t"
        }
        .snap()
        .is_none());
    }
}
