//! What several test suites share besides their data: a deterministic
//! generator, random curves, a brick of a volume, and reading the `.npy`
//! frames `tvr render` writes.

use std::path::Path;
use tvr_transfer::Curve;
use tvr_volume::Densities;

/// A small deterministic generator (xorshift64*), so failures reproduce.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in `[0, 1)`.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    /// Uniform in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next() * (hi - lo + 1) as f64) as usize % (hi - lo + 1)
    }
}

/// A random curve of 1 to `most` points with `y` in `[0, max_y)`.
pub fn random_curve(rng: &mut Rng, max_y: f64, most: usize) -> Curve {
    let n = rng.int(1, most);
    let mut xs: Vec<f64> = (0..n).map(|_| rng.next()).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    Curve::new(xs.into_iter().map(|x| (x, rng.range(0.0, max_y))).collect())
        .expect("increasing x in [0, 1)")
}

/// An `n³` volume of dense pseudo-random densities in `[0, 1]` and
/// constant faint curves: nothing to skip or terminate, so a frame's work
/// grows with its slices (for tests that need a long frame).
pub fn dense_scene(n: usize) -> (Densities, tvr_transfer::TransferFunction) {
    let vol = Densities {
        dims: [n; 3],
        data: (0..n * n * n)
            .map(|i| ((i * 7919) % 251) as f32 / 250.0)
            .collect(),
    };
    let tf = tvr_transfer::TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(0.8),
            Curve::constant(0.6),
            Curve::constant(0.02),
        ],
    };
    (vol, tf)
}

/// The voxels `[lo, hi)` of `d`, as one rank holds them.
pub fn crop(d: &Densities, lo: [usize; 3], hi: [usize; 3]) -> Densities {
    let dims = std::array::from_fn(|a| hi[a] - lo[a]);
    let mut data = Vec::new();
    for k in lo[2]..hi[2] {
        for j in lo[1]..hi[1] {
            let row = d.dims[0] * (j + d.dims[1] * k);
            data.extend_from_slice(&d.data[row + lo[0]..row + hi[0]]);
        }
    }
    Densities { dims, data }
}

/// A `.npy` of `<f4`, H × W × 4, as `tvr render` writes it: `(H, W,
/// pixels)`.
pub fn read_npy(path: &Path) -> (usize, usize, Vec<f32>) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..6], b"\x93NUMPY", "{}", path.display());
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + hl]).expect("an ASCII header");
    assert!(header.contains("'<f4'"), "{header}");
    let shape = &header[header.find("'shape': (").expect("a shape") + 10..];
    let dims: Vec<usize> = shape[..shape.find(')').expect("a closed shape")]
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let px: Vec<f32> = b[10 + hl..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(px.len(), dims[0] * dims[1] * 4, "{}", path.display());
    (dims[0], dims[1], px)
}

/// Whether `tvr render --backend gpu` (the binary `tvr`) finds an adapter
/// here; `false` after a skip line, and a failure under CI (`CI=true`),
/// where lavapipe must be installed.
pub fn have_gpu(tvr: &str) -> bool {
    let out = std::env::temp_dir().join(format!("tvr-gpu-probe-{}.npy", std::process::id()));
    let r = std::process::Command::new(tvr)
        .args([
            "render",
            "synthetic:8x8x8",
            "--width",
            "8",
            "--height",
            "8",
            "--backend",
            "gpu",
            "-o",
        ])
        .arg(&out)
        .output()
        .expect("tvr runs");
    let _ = std::fs::remove_file(&out);
    if r.status.success() {
        return true;
    }
    let err = String::from_utf8_lossy(&r.stderr).trim().to_string();
    assert!(
        !crate::in_ci(),
        "CI=true, where the GPU backend must run (lavapipe): {err}"
    );
    crate::skip(&format!("needs a Vulkan adapter: {err}"));
    false
}
