//! The light buffer: an `R × R` transmittance map on the plane through the
//! origin perpendicular to `l`, its bilinear lookup, and the optional
//! forward-scattering blur.

use rayon::prelude::*;
use tvr_scene::DVec3;
use tvr_slicing::LightFrame;

/// Transmittance per texel, `i` fastest, initialised to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct LightBuffer {
    /// Resolution `R`.
    pub res: usize,
    /// `R × R` transmittances (`f32`: the kernels compute in `f32`, and
    /// ranks exchange `f32` maps).
    pub t: Vec<f32>,
}

impl LightBuffer {
    /// A buffer of full transmittance.
    pub fn ones(res: usize) -> LightBuffer {
        LightBuffer {
            res,
            t: vec![1.0; res * res],
        }
    }

    /// From a transmittance map in `f32` (as exchanged between ranks).
    pub fn from_f32(res: usize, map: &[f32]) -> LightBuffer {
        LightBuffer {
            res,
            t: map.to_vec(),
        }
    }

    /// As `f32`, for exchange between ranks.
    pub fn to_f32(&self) -> Vec<f32> {
        self.t.clone()
    }

    /// Bilinear lookup at world point `p`: at `(s, t)` from
    /// [`LightFrame::coords`], indices clamped to `[0, R − 1]`.
    #[inline(always)]
    pub fn lookup(&self, frame: &LightFrame, p: DVec3) -> f64 {
        let (s, t) = frame.coords(p);
        let last = self.res as isize - 1;
        // floor without a libm call; lookups lie within a texel of the map.
        let (si, ti) = (floor_near(s), floor_near(t));
        let (fs, ft) = (s - si as f64, t - ti as f64);
        let i0 = si.clamp(0, last) as usize;
        let i1 = (si + 1).clamp(0, last) as usize;
        let j0 = ti.clamp(0, last) as usize;
        let j1 = (ti + 1).clamp(0, last) as usize;
        let r = self.res;
        let t = |i: usize| self.t[i] as f64;
        let a = t(i0 + r * j0) + fs * (t(i1 + r * j0) - t(i0 + r * j0));
        let b = t(i0 + r * j1) + fs * (t(i1 + r * j1) - t(i0 + r * j1));
        a + ft * (b - a)
    }

    /// Forward scattering: `T ← G_σ ∗ T`, a separable normalised Gaussian of
    /// `sigma` texels truncated at `⌈3σ⌉`, clamp-to-edge: along rows into a
    /// scratch map, then along columns back. Both passes run over rows in
    /// parallel (the column pass over bands of rows, a block of columns at
    /// a time), [`LANES`] outputs at a time in registers over all the taps
    /// (which vectorises); each output is still the sum over the taps in
    /// order, so the result is the plain loops' bit for bit.
    pub fn blur(&mut self, sigma: f64) {
        self.blur_of(sigma, None)
    }

    /// [`Self::blur`] of the map whose row `j` is `other`'s, except texels
    /// `x0..=x1` where `own[j]` is `Some((x0, x1))`, which are this
    /// buffer's, into this buffer: what an update left as it was in
    /// `other` needs no copy first.
    pub fn blur_over(&mut self, sigma: f64, other: &LightBuffer, own: Owned<'_>) {
        assert!(other.res == self.res && own.len() == self.res);
        assert!(own.iter().flatten().all(|&(a, z)| a <= z && z < self.res));
        self.blur_of(sigma, Some((other, own)))
    }

    fn blur_of(&mut self, sigma: f64, src: Option<(&LightBuffer, Owned<'_>)>) {
        let radius = (3.0 * sigma).ceil() as isize;
        let r = self.res;
        if radius <= 0 || sigma <= 0.0 || r == 0 {
            if let Some((other, own)) = src {
                // No blur: the map itself.
                for (j, own) in own.iter().enumerate() {
                    let (mine, theirs) = (&mut self.t[j * r..(j + 1) * r], &other.t[j * r..]);
                    let (a, z) = own.unwrap_or((r, r - 1));
                    mine[..a].copy_from_slice(&theirs[..a]);
                    mine[z + 1..].copy_from_slice(&theirs[z + 1..r]);
                }
            }
            return;
        }
        let w: Vec<f64> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let sum: f64 = w.iter().sum();
        let w: Vec<f32> = w.iter().map(|x| (x / sum) as f32).collect();
        let tasks = r.div_ceil(8 * rayon::current_num_threads()).max(1);
        // The scratch map's rows a cache line longer than the map's, so
        // that a block's taps (rows `stride` apart) fall in different L1
        // sets: at 4 KiB apart (512 texels) they all took the same few.
        let stride = r + 8;
        let mut tmp = vec![0.0; stride * r];
        let mine = &self.t;
        // Row `j` of the map: a row, and the texels of this buffer's that
        // replace a part of it.
        let input = |j: usize| -> (&[f32], Patched<'_>) {
            let (at, mine) = (j * r..(j + 1) * r, &mine[j * r..(j + 1) * r]);
            match src {
                None => (mine, None),
                Some((other, own)) => (&other.t[at], own[j].map(|(a, z)| (a, &mine[a..=z]))),
            }
        };
        tmp.par_chunks_mut(stride)
            .with_max_len(tasks)
            .enumerate()
            .for_each_init(Vec::new, |ext, (j, out)| {
                let (row, patch) = input(j);
                blur_row(row, patch, &mut out[..r], &w, ext)
            });
        // The column pass in bands of rows, each band column block by
        // column block: the taps' rows of one block then stay in L1 from
        // one output row to the next (row by row, each output row read
        // its taps' whole rows, from L2).
        let tmp = &tmp;
        self.t
            .par_chunks_mut(r * tasks)
            .enumerate()
            .for_each(|(b, band)| blur_columns(tmp, stride, b * tasks, band, &w));
    }
}

/// Per row, the texels `x0..=x1` of [`LightBuffer::blur_over`]'s buffer
/// that replace the other buffer's.
type Owned<'a> = &'a [Option<(usize, usize)>];

/// A row of the map: `row`, with `patch.1` in place of its texels from
/// `patch.0` on.
type Patched<'a> = Option<(usize, &'a [f32])>;

/// Row `src` (with `patch`) blurred by the taps `w` (`2·radius + 1`,
/// centred) into `out`, clamp-to-edge: `out[i] = Σ_k w_k ·
/// src[clamp(i + k − radius)]`, `k` in order. `ext` is scratch.
fn blur_row(src: &[f32], patch: Patched<'_>, out: &mut [f32], w: &[f32], ext: &mut Vec<f32>) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { blur_row_avx2(src, patch, out, w, ext) };
    }
    blur_row_body(src, patch, out, w, ext)
}

/// [`blur_row_body`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn blur_row_avx2(
    src: &[f32],
    patch: Patched<'_>,
    out: &mut [f32],
    w: &[f32],
    ext: &mut Vec<f32>,
) {
    blur_row_body(src, patch, out, w, ext)
}

#[inline(always)]
fn blur_row_body(src: &[f32], patch: Patched<'_>, out: &mut [f32], w: &[f32], ext: &mut Vec<f32>) {
    let (n, radius) = (src.len(), w.len() / 2);
    // The row (patched) padded with its end texels (clamp-to-edge), then
    // zeros to a whole block: `ext[i + k] = src[clamp(i + k − radius)]`.
    ext.clear();
    ext.resize(radius, 0.0);
    ext.extend_from_slice(src);
    if let Some((a, p)) = patch {
        ext[radius + a..radius + a + p.len()].copy_from_slice(p);
    }
    let (first, last) = (ext[radius], ext[radius + n - 1]);
    ext[..radius].fill(first);
    ext.extend(std::iter::repeat_n(last, radius));
    ext.resize(n + 2 * radius + LANES, 0.0);
    for (i, out) in out.chunks_mut(LANES).enumerate() {
        let mut acc = [0.0; LANES];
        for (k, &wk) in w.iter().enumerate() {
            tap(&mut acc, wk, &ext[i * LANES + k..]);
        }
        out.copy_from_slice(&acc[..out.len()]);
    }
}

/// Rows `j0..` of the column pass over the map `tmp` (its rows blurred
/// already, `stride` apart) by the taps `w` into `band` (whole rows of
/// the output), clamp-to-edge:
/// `out[j][i] = Σ_k w_k · tmp[clamp(j + k − radius)][i]`, `k` in order.
fn blur_columns(tmp: &[f32], stride: usize, j0: usize, band: &mut [f32], w: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { blur_columns_avx2(tmp, stride, j0, band, w) };
    }
    blur_columns_body(tmp, stride, j0, band, w)
}

/// [`blur_columns_body`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn blur_columns_avx2(tmp: &[f32], stride: usize, j0: usize, band: &mut [f32], w: &[f32]) {
    blur_columns_body(tmp, stride, j0, band, w)
}

#[inline(always)]
fn blur_columns_body(tmp: &[f32], stride: usize, j0: usize, band: &mut [f32], w: &[f32]) {
    let r = tmp.len() / stride;
    let (radius, last) = ((w.len() / 2) as isize, r as isize - 1);
    // Row `j + k − radius` of the map, clamped.
    let row = |j: usize, k: usize| -> &[f32] {
        let jj = (j as isize + k as isize - radius).clamp(0, last) as usize;
        &tmp[jj * stride..jj * stride + r]
    };
    let whole = r - r % LANES;
    for i in (0..whole).step_by(LANES) {
        for (dj, out) in band.chunks_mut(r).enumerate() {
            let mut acc = [0.0; LANES];
            for (k, &wk) in w.iter().enumerate() {
                tap(&mut acc, wk, &row(j0 + dj, k)[i..]);
            }
            out[i..i + LANES].copy_from_slice(&acc);
        }
    }
    for (dj, out) in band.chunks_mut(r).enumerate() {
        for (i, o) in out.iter_mut().enumerate().skip(whole) {
            *o = w
                .iter()
                .enumerate()
                .fold(0.0, |acc, (k, &wk)| acc + wk * row(j0 + dj, k)[i]);
        }
    }
}

/// Outputs a blur step keeps in registers: eight `ymm` sums, enough to
/// hide the adds' latency (16 measured 1.3 times slower a frame).
const LANES: usize = 32;

/// `acc[l] += wk · x[l]` for the block's lanes (separate multiply and add,
/// as the plain loops round).
#[inline(always)]
fn tap(acc: &mut [f32; LANES], wk: f32, x: &[f32]) {
    let x: &[f32; LANES] = x[..LANES].try_into().expect("a whole block");
    for (a, &x) in acc.iter_mut().zip(x) {
        *a += wk * x;
    }
}

/// `⌊x⌋` for `x > −2²⁰` (truncation after a shift; no libm call).
#[inline(always)]
pub(crate) fn floor_near(x: f64) -> isize {
    const SHIFT: f64 = (1u64 << 20) as f64;
    (x + SHIFT) as isize - (1 << 20)
}

/// The scattering blur's width in texels: `σ = s·√(Δ/(l·h))` world units
/// over the texel size `2a/R`.
pub fn scatter_sigma(strength: f64, spacing: f64, l_dot_h: f64, frame: &LightFrame) -> f64 {
    strength * (spacing / l_dot_h).sqrt() / frame.texel_size()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_over_another_buffer_equals_the_blur_of_the_rows_it_names() {
        let mut next = crate::uniforms();
        for &(res, sigma) in &[(9usize, 1.2), (16, 0.1), (33, 2.5), (5, 0.0)] {
            let map = |next: &mut dyn FnMut() -> f64| LightBuffer {
                res,
                t: (0..res * res).map(|_| next() as f32).collect(),
            };
            let (mine, other) = (map(&mut next), map(&mut next));
            // Rows wholly `other`'s, or with a span of this buffer's (the
            // ends among them).
            let own: Vec<Option<(usize, usize)>> = (0..res)
                .map(|_| {
                    let u = next();
                    let a = (next() * res as f64) as usize;
                    let z = a + ((next() * (res - a) as f64) as usize);
                    match u {
                        u if u < 0.3 => None,
                        u if u < 0.4 => Some((0, res - 1)),
                        u if u < 0.5 => Some((0, z)),
                        u if u < 0.6 => Some((a, res - 1)),
                        _ => Some((a, z)),
                    }
                })
                .collect();
            // The map it names, built row by row, then blurred.
            let mut want = other.clone();
            for (j, &own) in own.iter().enumerate() {
                if let Some((a, z)) = own {
                    let row = j * res;
                    want.t[row + a..=row + z].copy_from_slice(&mine.t[row + a..=row + z]);
                }
            }
            want.blur(sigma);
            let mut got = mine;
            got.blur_over(sigma, &other, &own);
            assert!(got == want, "R = {res}, σ = {sigma}");
        }
    }

    #[test]
    fn blur_equals_the_references_plain_loops_within_f32_rounding() {
        let mut next = crate::uniforms();
        // Maps smaller than the kernel, about its size, and larger; widths
        // of under a texel to several.
        for (case, &res) in [0usize, 1, 2, 3, 5, 8, 13, 21, 40, 64].iter().enumerate() {
            for &sigma in &[0.2, 0.7, 1.5, 3.3, 6.0] {
                let t: Vec<f32> = (0..res * res).map(|_| next() as f32).collect();
                let mut got = LightBuffer { res, t: t.clone() };
                got.blur(sigma);
                let mut want: Vec<f64> = t.iter().map(|&v| v as f64).collect();
                crate::reference::blur(&mut want, res, sigma);
                // The same sums in `f32`: a few units of its last place.
                let worst = got
                    .t
                    .iter()
                    .zip(&want)
                    .map(|(&a, &b)| (a as f64 - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst < 1e-6,
                    "case {case}: R = {res}, σ = {sigma}: {worst:e}"
                );
            }
        }
    }

    #[test]
    fn blur_conserves_a_constant_and_spreads_a_spike() {
        let mut b = LightBuffer::ones(16);
        b.blur(1.5);
        assert!(b.t.iter().all(|&v| (v - 1.0).abs() < 1e-6));
        let mut b = LightBuffer {
            res: 16,
            t: vec![0.0; 256],
        };
        b.t[8 + 16 * 8] = 1.0;
        b.blur(1.0);
        let total: f32 = b.t.iter().sum();
        assert!((total - 1.0).abs() < 1e-6, "mass {total}");
        assert!(b.t[8 + 16 * 8] < 0.5 && b.t[9 + 16 * 8] > 0.0);
    }
}
