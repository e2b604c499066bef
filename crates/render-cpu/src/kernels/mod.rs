//! The vector kernels of both passes, written once over a small lanes
//! interface ([`lanes::Lanes`]) and instantiated for AVX-512 (sixteen
//! `f32` lanes), AVX2 + FMA (eight) and plain Rust (one lane, the
//! portable fallback), the widest chosen once at run time ([`Backend`]).
//! The optical model's formulas are [`optics`]'s; the curves [`curves`]';
//! the sampler [`sample`]'s; the kernel bodies [`eye`] and [`light`].

pub(crate) mod curves;
mod eye;
mod lanes;
mod light;
pub(crate) mod optics;
mod portable;
pub(crate) mod sample;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;

pub(crate) use curves::Curves;
pub(crate) use portable::Portable;
pub(crate) use sample::Volume;

use tvr_scene::DVec3;

/// Most slices in one block of the render pass.
pub(crate) const MAX_BLOCK: usize = 8;

/// One row of the eye buffer, as planes of `f32` (red, green, blue,
/// alpha), and each pixel's opacity-correction exponent `Δ/|dir·h|/δ`.
pub(crate) struct Pixels<'a> {
    pub red: &'a mut [f32],
    pub green: &'a mut [f32],
    pub blue: &'a mut [f32],
    pub alpha: &'a mut [f32],
    pub exps: &'a [f32],
}

impl Pixels<'_> {
    /// Whether pixels `x0..=x1` lie in every plane.
    pub fn fits(&self, x0: usize, x1: usize) -> bool {
        let w = self.alpha.len();
        (x1 < w || x0 > x1)
            && self.red.len() == w
            && self.green.len() == w
            && self.blue.len() == w
            && self.exps.len() == w
    }
}

/// What the eye kernel needs of a row: the sampler, the row's rays
/// (pixel `x` of the image looks along `d0 + x·dx`; the row's first pixel
/// is image column `column`), the camera and slicing geometry in voxel
/// units (`v = p·scale + offset`), termination, shading and the light
/// buffer's frame.
pub(crate) struct EyeRow<'a> {
    pub vol: Volume<'a>,
    pub eye: DVec3,
    pub scale: DVec3,
    pub offset: DVec3,
    pub h: DVec3,
    pub d0: DVec3,
    pub dx: DVec3,
    pub column: usize,
    /// Pixels stop at this alpha (above 1: never).
    pub stop: f32,
    pub ka: f32,
    pub kd: f32,
    pub front_to_back: bool,
    /// Light buffer resolution, axes and half width.
    pub res: usize,
    pub e_x: DVec3,
    pub e_y: DVec3,
    pub half_width: f64,
}

/// A slice of an eye block: plane `c − eye·h`, its light buffer `T_k`,
/// and the row's pixels `x0..=x1` it covers (none where `x0 > x1`).
#[derive(Clone, Copy)]
pub(crate) struct BlockSlice<'a> {
    pub plane: f64,
    pub light: &'a [f32],
    pub x0: usize,
    pub x1: usize,
}

/// What the light kernels need: the sampler, the step between texels'
/// samples along a row (voxel units), the light's exponent `Δ/(l·h)/δ`
/// and the transmittance below which a texel stops.
pub(crate) struct LightRow<'a> {
    pub vol: Volume<'a>,
    pub step: DVec3,
    pub exponent: f32,
    pub stop: f32,
}

/// A slice of a light block: texel `i`'s sample at `base + i·step`, over
/// texels `x0..=x1` (none where `x0 > x1`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightSlice {
    pub base: DVec3,
    pub x0: usize,
    pub x1: usize,
}

/// Kernels of the row loops, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The plain loops, in `f64` (also where a field is too large for the
    /// kernels' 32-bit indices).
    Scalar,
    /// The kernels in one `f32` lane of plain Rust (any CPU).
    Portable,
    /// The kernels in eight `f32` lanes (AVX2 + FMA).
    Avx2,
    /// The kernels in sixteen `f32` lanes (AVX-512 F).
    Avx512,
}

impl Simd {
    /// The widest of `self` that this CPU runs.
    pub fn available(self) -> Simd {
        match self {
            Simd::Scalar => Simd::Scalar,
            widest => Backend::new(widest).level(),
        }
    }

    /// Its name in `tvr bench`'s output (`kernels`): the instruction set
    /// and the lanes' type, `avx512-f32`, `avx2-f32`, `portable-f32` or
    /// `scalar-f64`.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Scalar => "scalar-f64",
            Simd::Portable => "portable-f32",
            Simd::Avx2 => "avx2-f32",
            Simd::Avx512 => "avx512-f32",
        }
    }
}

/// The kernels that run, chosen once per pass from what the CPU has.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Backend {
    /// One lane of plain Rust.
    Portable,
    /// Eight lanes, AVX2 + FMA.
    #[cfg(target_arch = "x86_64")]
    Avx2(avx2::Avx2),
    /// Sixteen lanes, AVX-512 F.
    #[cfg(target_arch = "x86_64")]
    Avx512(avx512::Avx512),
}

#[cfg(target_arch = "x86_64")]
static AVX2: std::sync::LazyLock<Option<avx2::Avx2>> = std::sync::LazyLock::new(avx2::Avx2::detect);
#[cfg(target_arch = "x86_64")]
static AVX512: std::sync::LazyLock<Option<avx512::Avx512>> =
    std::sync::LazyLock::new(avx512::Avx512::detect);

impl Backend {
    /// The widest kernels up to `widest` that this CPU runs.
    pub(crate) fn new(widest: Simd) -> Backend {
        #[cfg(target_arch = "x86_64")]
        {
            if widest >= Simd::Avx512 {
                if let Some(t) = *AVX512 {
                    return Backend::Avx512(t);
                }
            }
            if widest >= Simd::Avx2 {
                if let Some(t) = *AVX2 {
                    return Backend::Avx2(t);
                }
            }
        }
        let _ = widest;
        Backend::Portable
    }

    /// The level this is.
    pub(crate) fn level(self) -> Simd {
        match self {
            Backend::Portable => Simd::Portable,
            #[cfg(target_arch = "x86_64")]
            Backend::Avx2(_) => Simd::Avx2,
            #[cfg(target_arch = "x86_64")]
            Backend::Avx512(_) => Simd::Avx512,
        }
    }

    /// [`eye::eye_block`]: draws a block of slices into one eye-buffer
    /// row; returns the samples evaluated.
    ///
    /// # Safety
    /// `e.vol` as [`Volume`] says.
    pub(crate) unsafe fn eye_block(
        self,
        e: &EyeRow<'_>,
        c: &Curves,
        px: &mut Pixels<'_>,
        slices: &[BlockSlice<'_>],
    ) -> u64 {
        // SAFETY: the caller's `Volume`; each token proves its features.
        unsafe {
            match self {
                Backend::Portable => eye::eye_block(Portable, e, c, px, slices),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx2(t) => avx2_eye_block(t, e, c, px, slices),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx512(t) => avx512_eye_block(t, e, c, px, slices),
            }
        }
    }

    /// [`light::light_block`]: the light updates of a block of slices
    /// over one row; returns the samples evaluated.
    ///
    /// # Safety
    /// `k.vol` as [`Volume`] says.
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn light_block(
        self,
        k: &LightRow<'_>,
        c: &Curves,
        src: &[f32],
        outs: &mut [&mut [f32]],
        a: usize,
        z: usize,
        slices: &[LightSlice],
    ) -> u64 {
        // SAFETY: the caller's `Volume`; each token proves its features.
        unsafe {
            match self {
                Backend::Portable => light::light_block(Portable, k, c, src, outs, a, z, slices),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx2(t) => avx2_light_block(t, k, c, src, outs, a, z, slices),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx512(t) => avx512_light_block(t, k, c, src, outs, a, z, slices),
            }
        }
    }

    /// [`light::light_row`]: one slice's light update of a row, in place;
    /// returns the samples evaluated.
    ///
    /// # Safety
    /// `k.vol` as [`Volume`] says.
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn light_row(
        self,
        k: &LightRow<'_>,
        c: &Curves,
        row: &mut [f32],
        x0: usize,
        x1: usize,
        base: DVec3,
    ) -> u64 {
        // SAFETY: the caller's `Volume`; each token proves its features.
        unsafe {
            match self {
                Backend::Portable => light::light_row(Portable, k, c, row, x0, x1, base),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx2(t) => avx2_light_row(t, k, c, row, x0, x1, base),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx512(t) => avx512_light_row(t, k, c, row, x0, x1, base),
            }
        }
    }

    /// [`light::sample_row`], for the sampling ceiling.
    ///
    /// # Safety
    /// `vol` as [`Volume`] says, owning the whole grid of `grid`³ voxels.
    pub(crate) unsafe fn sample_row(
        self,
        vol: &Volume<'_>,
        first: DVec3,
        step: DVec3,
        n: usize,
        grid: f64,
    ) -> (f64, usize) {
        // SAFETY: the caller's `Volume`; each token proves its features.
        unsafe {
            match self {
                Backend::Portable => light::sample_row(Portable, vol, first, step, n, grid),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx2(t) => avx2_sample_row(t, vol, first, step, n, grid),
                #[cfg(target_arch = "x86_64")]
                Backend::Avx512(t) => avx512_sample_row(t, vol, first, step, n, grid),
            }
        }
    }
}

/// The entry points of one instruction set: the generic bodies compiled
/// with its features, where the lanes' intrinsics inline.
macro_rules! entry_points {
    ($feat:literal, $tok:ty, $eye:ident, $block:ident, $row:ident, $sample:ident) => {
        /// [`eye::eye_block`] compiled for these features.
        ///
        /// # Safety
        /// The token's features; `e.vol` as [`Volume`] says.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        unsafe fn $eye(
            t: $tok,
            e: &EyeRow<'_>,
            c: &Curves,
            px: &mut Pixels<'_>,
            slices: &[BlockSlice<'_>],
        ) -> u64 {
            // SAFETY: the caller's conditions.
            unsafe { eye::eye_block(t, e, c, px, slices) }
        }

        /// [`light::light_block`] compiled for these features.
        ///
        /// # Safety
        /// The token's features; `k.vol` as [`Volume`] says.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $block(
            t: $tok,
            k: &LightRow<'_>,
            c: &Curves,
            src: &[f32],
            outs: &mut [&mut [f32]],
            a: usize,
            z: usize,
            slices: &[LightSlice],
        ) -> u64 {
            // SAFETY: the caller's conditions.
            unsafe { light::light_block(t, k, c, src, outs, a, z, slices) }
        }

        /// [`light::light_row`] compiled for these features.
        ///
        /// # Safety
        /// The token's features; `k.vol` as [`Volume`] says.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $row(
            t: $tok,
            k: &LightRow<'_>,
            c: &Curves,
            row: &mut [f32],
            x0: usize,
            x1: usize,
            base: DVec3,
        ) -> u64 {
            // SAFETY: the caller's conditions.
            unsafe { light::light_row(t, k, c, row, x0, x1, base) }
        }

        /// [`light::sample_row`] compiled for these features.
        ///
        /// # Safety
        /// The token's features; `vol` as [`Volume`] says.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        unsafe fn $sample(
            t: $tok,
            vol: &Volume<'_>,
            first: DVec3,
            step: DVec3,
            n: usize,
            grid: f64,
        ) -> (f64, usize) {
            // SAFETY: the caller's conditions.
            unsafe { light::sample_row(t, vol, first, step, n, grid) }
        }
    };
}

entry_points!(
    "avx2,fma",
    avx2::Avx2,
    avx2_eye_block,
    avx2_light_block,
    avx2_light_row,
    avx2_sample_row
);
entry_points!(
    "avx512f,avx2,fma",
    avx512::Avx512,
    avx512_eye_block,
    avx512_light_block,
    avx512_light_row,
    avx512_sample_row
);
