//! Trilinear sampling of a density grid (a whole volume or a brick with its
//! ghost voxels) at texture coordinates of the whole volume.

use tvr_scene::DVec3;
use tvr_volume::Densities;

/// Densities of voxels `origin .. origin + dims` of a `global`-sized grid.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// The held densities, `i` fastest.
    pub data: &'a [f32],
    /// Held voxels along each axis.
    pub dims: [usize; 3],
    /// Global index of the first held voxel.
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
}

impl<'a> Field<'a> {
    /// The whole volume.
    pub fn whole(d: &'a Densities) -> Field<'a> {
        Field {
            data: &d.data,
            dims: d.dims,
            origin: [0; 3],
            global: d.dims,
        }
    }

    /// Trilinear, clamp-to-edge sample at texture coordinate `u`: voxel
    /// centres sit at `(i + ½)/n`, so the continuous index is `u·n − ½`.
    #[inline]
    pub fn sample(&self, u: DVec3) -> f64 {
        let mut i0 = [0usize; 3];
        let mut i1 = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let n = self.global[a];
            let x = u[a] * n as f64 - 0.5;
            let fl = x.floor();
            f[a] = x - fl;
            let i = fl as isize;
            let last = n as isize - 1;
            i0[a] = (i.clamp(0, last) as usize) - self.origin[a];
            i1[a] = ((i + 1).clamp(0, last) as usize) - self.origin[a];
        }
        let (nx, nxy) = (self.dims[0], self.dims[0] * self.dims[1]);
        let at = |x: usize, y: usize, z: usize| self.data[x + nx * y + nxy * z] as f64;
        let lerp = |a: f64, b: f64, t: f64| a + t * (b - a);
        let c00 = lerp(at(i0[0], i0[1], i0[2]), at(i1[0], i0[1], i0[2]), f[0]);
        let c10 = lerp(at(i0[0], i1[1], i0[2]), at(i1[0], i1[1], i0[2]), f[0]);
        let c01 = lerp(at(i0[0], i0[1], i1[2]), at(i1[0], i0[1], i1[2]), f[0]);
        let c11 = lerp(at(i0[0], i1[1], i1[2]), at(i1[0], i1[1], i1[2]), f[0]);
        lerp(lerp(c00, c10, f[1]), lerp(c01, c11, f[1]), f[2])
    }
}
