//! Scenes for translucentvr: the camera, the light and the render settings,
//! read from the seed's 9-line config, a TOML scene file or a bare volume
//! path, with command-line overrides, in docs/design.md's world-space
//! conventions. Loading a scene yields the densities and the transfer
//! function the renderers take.

mod camera;
mod seed_config;
mod toml_scene;

pub use camera::{Basis, Camera, Up, MAX_ELEVATION, MAX_IMAGE_SIDE};
pub use glam::DVec3;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
pub use tvr_error::{FileError, Result};
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::{Header, ReadOptions, SignedAxis, Snapped, SubVolume, Volume};

/// The [`Up`] of a signed voxel axis.
fn up_of(a: SignedAxis) -> Up {
    match (a.axis, a.sign > 0.0) {
        (0, true) => Up::PosX,
        (0, false) => Up::NegX,
        (1, true) => Up::PosY,
        (1, false) => Up::NegY,
        (_, true) => Up::PosZ,
        (_, false) => Up::NegZ,
    }
}

/// Where the light comes from: the direction *toward* the light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightDir {
    /// Fixed to the camera, in camera coordinates (`+x` right, `+y` up, `+z`
    /// toward the viewer), as in the seed.
    Camera(DVec3),
    /// Fixed in world coordinates.
    World(DVec3),
}

/// The default light: `normalize(−0.4, 0.6, 1.0)` in camera coordinates.
pub const DEFAULT_LIGHT: [f64; 3] = [-0.4, 0.6, 1.0];

/// The directional light and the shading constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction toward the light.
    pub dir: LightDir,
    /// `k_a`: unshadowed part of a sample's colour.
    pub ambient: f64,
    /// `k_d`: shadowed part, multiplied by the light buffer's transmittance.
    pub diffuse: f64,
    /// Forward-scattering strength `s` (0 = off).
    pub scattering: f64,
}

impl Default for Light {
    fn default() -> Self {
        Light {
            dir: LightDir::Camera(DVec3::from(DEFAULT_LIGHT)),
            ambient: 0.0,
            diffuse: 1.0,
            scattering: 0.0,
        }
    }
}

impl Light {
    /// The unit world-space direction toward the light for `camera`.
    pub fn world_dir(&self, camera: &Camera) -> DVec3 {
        match self.dir {
            LightDir::World(v) => v.normalize(),
            LightDir::Camera(v) => {
                let b = camera.basis();
                let v = v.normalize();
                (v.x * b.r + v.y * b.u - v.z * b.f).normalize()
            }
        }
    }
}

/// How a distributed frame splits the work (seed config line 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decomposition {
    /// A grid of bricks, one per rank.
    ObjDiv,
    /// Whole volume on every rank, a range of slices each.
    HalfVecDiv,
    /// Chosen by the cost model.
    Auto,
}

impl Decomposition {
    /// `objdiv`, `halfvecdiv` or `auto`.
    pub fn parse(s: &str) -> std::result::Result<Decomposition, String> {
        match s {
            "objdiv" => Ok(Decomposition::ObjDiv),
            "halfvecdiv" => Ok(Decomposition::HalfVecDiv),
            "auto" => Ok(Decomposition::Auto),
            w => Err(format!(
                "expected `objdiv`, `halfvecdiv` or `auto`, found `{w}`"
            )),
        }
    }

    /// The word as written in files.
    pub fn name(self) -> &'static str {
        match self {
            Decomposition::ObjDiv => "objdiv",
            Decomposition::HalfVecDiv => "halfvecdiv",
            Decomposition::Auto => "auto",
        }
    }
}

/// The most slices a frame may have (the seed's largest volume, 1877
/// slices deep, is drawn with 2816).
pub const MAX_SLICES: usize = 65536;
/// The largest light buffer, `R × R` (at 8192, 512 MiB of `f64` a copy).
pub const MAX_SHADOW_RES: usize = 8192;

/// Which renderer draws the frames (`--backend`, TOML `backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// The CPU renderer.
    Cpu,
    /// The GPU renderer, on any adapter (a software one too).
    Gpu,
    /// A hardware GPU when there is one, else the CPU.
    #[default]
    Auto,
}

impl Backend {
    /// `cpu`, `gpu` or `auto`.
    pub fn parse(s: &str) -> std::result::Result<Backend, String> {
        match s {
            "cpu" => Ok(Backend::Cpu),
            "gpu" => Ok(Backend::Gpu),
            "auto" => Ok(Backend::Auto),
            w => Err(format!("expected `cpu`, `gpu` or `auto`, found `{w}`")),
        }
    }
}

/// How the CPU renderer keeps the held voxels (`--voxel-layout`, TOML
/// `voxel_layout`; docs/design.md, "Memory"): the same picture, bit for
/// bit, either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VoxelLayout {
    /// Bricks (faster to sample) unless they would break the memory bound
    /// (16-bit data above about 123 M voxels), then rows.
    #[default]
    Auto,
    /// Always 8³ bricks with an apron: 1.42 of the stored bytes.
    Bricks,
    /// Always rows: the stored bytes (1 a voxel for 8-bit data, 2 for
    /// 16-bit), about 5–20 % slower frames.
    Rows,
}

impl VoxelLayout {
    /// `auto`, `bricks` or `rows`.
    pub fn parse(s: &str) -> std::result::Result<VoxelLayout, String> {
        match s {
            "auto" => Ok(VoxelLayout::Auto),
            "bricks" => Ok(VoxelLayout::Bricks),
            "rows" => Ok(VoxelLayout::Rows),
            w => Err(format!("expected `auto`, `bricks` or `rows`, found `{w}`")),
        }
    }
}

/// Render settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Render {
    /// Slice count; `None`: `⌈1.5·max(n)⌉`.
    pub slices: Option<usize>,
    /// Light-buffer resolution `R` (an `R × R` map).
    pub shadow_res: usize,
    /// Background colour, in `[0, 1]`.
    pub background: [f64; 3],
    /// Threads; `None`: all cores.
    pub threads: Option<usize>,
    /// Distribution over ranks.
    pub decomposition: Decomposition,
    /// The renderer.
    pub backend: Backend,
    /// The GPU adapter (an index of the machine's adapters); `None`: the
    /// rank's local index modulo the hardware adapters.
    pub gpu: Option<usize>,
    /// How the CPU renderer keeps the voxels.
    pub voxel_layout: VoxelLayout,
}

impl Default for Render {
    fn default() -> Self {
        Render {
            slices: None,
            shadow_res: 512,
            background: [0.0; 3],
            threads: None,
            decomposition: Decomposition::ObjDiv,
            backend: Backend::Auto,
            gpu: None,
            voxel_layout: VoxelLayout::Auto,
        }
    }
}

/// Where the transfer function comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum TransferSource {
    /// Four `.curve` files, R, G, B, A.
    Files([PathBuf; 4]),
    /// Curves given in the scene (TOML) or in code.
    Inline(TransferFunction),
    /// From the volume's histogram ([`TransferFunction::automatic`]).
    Auto,
}

/// A volume already in memory (an array handed over by the Python
/// package, or a file read once), which a scene reads its voxels from
/// instead of its `volume` file: the same header, boxes and
/// normalisation as a file's. Scenes compare it by identity.
#[derive(Clone)]
pub struct InMemory(pub Arc<Volume>);

impl std::fmt::Debug for InMemory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Not the voxels: a scene's debug output stays a few lines.
        let v = &self.0;
        write!(
            f,
            "InMemory({:?} {:?} {})",
            v.path,
            v.dims,
            v.voxel_type().name()
        )
    }
}

impl PartialEq for InMemory {
    fn eq(&self, o: &InMemory) -> bool {
        Arc::ptr_eq(&self.0, &o.0)
    }
}

/// Everything a frame needs to know, before the data is read.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The scene file (or the volume, for a bare volume).
    pub path: PathBuf,
    /// The volume file.
    pub volume: PathBuf,
    /// Mirror the volume along z.
    pub flipped: bool,
    /// Normalisation range in stored units; `None`: docs/design.md's default.
    pub range: Option<(f64, f64)>,
    /// The transfer curves.
    pub transfer: TransferSource,
    /// The camera.
    pub camera: Camera,
    /// The light.
    pub light: Light,
    /// Render settings.
    pub render: Render,
    /// Lines of the scene file that name the volume and the four curves
    /// (seed config: 1 and 2–5), so a missing file is traced to its line.
    pub lines: Option<[usize; 5]>,
    /// The scene or a flag named the up axis (`up`, `--up`): the file's
    /// orientation does not choose it.
    pub up_named: bool,
    /// What the volume's file says about its axes, snapped
    /// ([`Scene::orient`]); `None` when it says nothing.
    pub orientation: Option<Snapped>,
    /// The volume in memory, when the voxels come from there rather than
    /// from the `volume` file.
    pub memory: Option<InMemory>,
}

/// Command-line settings that override the scene file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--width`
    pub width: Option<usize>,
    /// `--height`
    pub height: Option<usize>,
    /// `--azimuth`
    pub azimuth: Option<f64>,
    /// `--elevation`
    pub elevation: Option<f64>,
    /// `--distance`
    pub distance: Option<f64>,
    /// `--fov`
    pub fov: Option<f64>,
    /// `--up`
    pub up: Option<Up>,
    /// `--slices`
    pub slices: Option<usize>,
    /// `--shadow-res`
    pub shadow_res: Option<usize>,
    /// `--light-camera x,y,z` or `--light-world x,y,z`
    pub light: Option<LightDir>,
    /// `--ambient`
    pub ambient: Option<f64>,
    /// `--diffuse`
    pub diffuse: Option<f64>,
    /// `--background r,g,b`
    pub background: Option<[f64; 3]>,
    /// `--scattering`
    pub scattering: Option<f64>,
    /// `--range lo,hi`
    pub range: Option<(f64, f64)>,
    /// `--threads` (0: all cores)
    pub threads: Option<usize>,
    /// `--decomposition`
    pub decomposition: Option<Decomposition>,
    /// `--backend`
    pub backend: Option<Backend>,
    /// `--gpu N`
    pub gpu: Option<usize>,
    /// `--voxel-layout`
    pub voxel_layout: Option<VoxelLayout>,
}

impl Overrides {
    /// Clamps an elevation beyond ±[`MAX_ELEVATION`] to it, returning the
    /// warning to show (the command line's and the Python package's).
    pub fn clamp_elevation(&mut self) -> Option<String> {
        let e = self.elevation.filter(|e| e.abs() > MAX_ELEVATION)?;
        let c = e.clamp(-MAX_ELEVATION, MAX_ELEVATION);
        self.elevation = Some(c);
        Some(format!(
            "--elevation {e} is beyond ±{MAX_ELEVATION}°; using {c}"
        ))
    }
}

/// File extensions that name a volume rather than a scene.
fn is_volume_name(path: &Path) -> bool {
    if path.to_str().is_some_and(|s| s.starts_with("synthetic:")) {
        return true;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    [
        ".volume", ".nrrd", ".nhdr", ".mhd", ".mha", ".vti", ".nii", ".nii.gz", ".raw",
    ]
    .iter()
    .any(|e| name.ends_with(e))
}

impl Scene {
    /// A scene of one volume with every default.
    pub fn for_volume(volume: impl Into<PathBuf>) -> Scene {
        let volume = volume.into();
        Scene {
            path: volume.clone(),
            volume,
            flipped: false,
            range: None,
            transfer: TransferSource::Auto,
            camera: Camera::default(),
            light: Light::default(),
            render: Render::default(),
            lines: None,
            up_named: false,
            orientation: None,
            memory: None,
        }
    }

    /// A scene of one volume in memory with every default; messages name
    /// the volume's `path`.
    pub fn for_memory(volume: Arc<Volume>) -> Scene {
        Scene {
            memory: Some(InMemory(volume.clone())),
            ..Scene::for_volume(&volume.path)
        }
    }

    /// Traces an error about file `named` (the `which`-th file the scene
    /// names) to the scene line that names it, when it is about the file
    /// as a whole (missing, a directory, unreadable).
    fn traced(&self, e: FileError, named: &Path, which: usize) -> FileError {
        match self.lines {
            Some(lines) if e.path == named && e.line.is_none() => FileError::at_line(
                &self.path,
                lines[which],
                format!("{}: {}", named.display(), e.message),
            ),
            _ => e,
        }
    }

    /// Reads a scene: a `.toml` scene file, a bare volume (by its
    /// extension), or else the seed's 9-line config.
    pub fn load(path: &Path) -> Result<Scene> {
        if is_volume_name(path) {
            if path.is_dir() && !path.starts_with("synthetic:") {
                return Err(FileError::new(path, "is a directory, not a file"));
            }
            let mut scene = Scene::for_volume(path);
            scene.orient();
            return Ok(scene);
        }
        let bytes = tvr_error::read_text_file(path, "scene file")?;
        let text = match std::str::from_utf8(&bytes) {
            Ok(t) if !t.contains('\0') => t,
            _ => {
                return Err(FileError::new(
                    path,
                    "is not a text file; a scene is a seed config (9 lines), a TOML scene or a volume file",
                ))
            }
        };
        let is_toml = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        let mut scene = if is_toml {
            toml_scene::parse(text, path)?
        } else {
            seed_config::parse(text, path)?
        };
        scene.orient();
        Ok(scene)
    }

    /// Takes the orientation the volume's file declares (docs/design.md,
    /// "Orientation"): snapped to the nearest axes; unless the scene named
    /// an up axis, the camera's up becomes the file's superior axis (world
    /// `+y` for a VTI `Direction`) and its front the anterior one (world
    /// `+z`), so that `az = el = 0` faces the face; a mirrored file is
    /// rendered with its left–right axis reversed ([`Scene::mirror`]).
    /// Reads the volume's header only; a header that cannot be read is
    /// left to the volume's read to report (with the scene line that names
    /// it), so a scene loads as before.
    pub fn orient(&mut self) {
        let o = self.read_header().ok().and_then(|h| h.orientation);
        self.set_orientation(o);
    }

    /// [`Scene::orient`] with the orientation given (a volume in memory
    /// read from a file keeps the file's): `None` declares nothing.
    pub fn set_orientation(&mut self, orientation: Option<tvr_volume::Orientation>) {
        self.orientation = orientation.and_then(|o| o.snap());
        if let (Some(o), false) = (&self.orientation, self.up_named) {
            self.camera.up = up_of(o.up());
            self.camera.front = Some(up_of(o.front()));
        }
    }

    /// The voxel axes to reverse when reading: the left–right axis of a
    /// mirrored file, and z for the seed's `flipped`.
    pub fn mirror(&self) -> [bool; 3] {
        let mut m = [false, false, self.flipped];
        if let Some(o) = self.orientation.as_ref().filter(|o| o.mirrored) {
            m[o.mirror_axis()] ^= true;
        }
        m
    }

    /// Applies command-line overrides and checks the result.
    pub fn apply(&mut self, o: &Overrides) -> Result<()> {
        let c = &mut self.camera;
        c.width = o.width.unwrap_or(c.width);
        c.height = o.height.unwrap_or(c.height);
        c.azimuth = o.azimuth.unwrap_or(c.azimuth);
        c.elevation = o.elevation.unwrap_or(c.elevation);
        c.distance = o.distance.unwrap_or(c.distance);
        c.fov_y = o.fov.unwrap_or(c.fov_y);
        if let Some(up) = o.up {
            c.up = up;
            c.front = None;
            self.up_named = true;
        }
        if o.slices.is_some() {
            self.render.slices = o.slices;
        }
        self.render.shadow_res = o.shadow_res.unwrap_or(self.render.shadow_res);
        if let Some(l) = o.light {
            self.light.dir = l;
        }
        self.light.ambient = o.ambient.unwrap_or(self.light.ambient);
        self.light.diffuse = o.diffuse.unwrap_or(self.light.diffuse);
        self.light.scattering = o.scattering.unwrap_or(self.light.scattering);
        if let Some(b) = o.background {
            self.render.background = b;
        }
        if o.range.is_some() {
            self.range = o.range;
        }
        if let Some(t) = o.threads {
            self.render.threads = (t > 0).then_some(t);
        }
        if let Some(d) = o.decomposition {
            self.render.decomposition = d;
        }
        if let Some(b) = o.backend {
            self.render.backend = b;
        }
        if let Some(v) = o.voxel_layout {
            self.render.voxel_layout = v;
        }
        if o.gpu.is_some() {
            self.render.gpu = o.gpu;
        }
        self.validate()
    }

    /// Checks every setting; the message names the flag.
    pub fn validate(&self) -> Result<()> {
        self.camera.validate()?;
        if self.render.slices == Some(0) {
            return Err(FileError::usage("--slices must be at least 1"));
        }
        if let Some(n) = self.render.slices.filter(|&n| n > MAX_SLICES) {
            return Err(FileError::usage(format!(
                "--slices {n}: must be at most {MAX_SLICES}"
            )));
        }
        if self.render.shadow_res == 0 {
            return Err(FileError::usage("--shadow-res must be at least 1"));
        }
        if self.render.shadow_res > MAX_SHADOW_RES {
            return Err(FileError::usage(format!(
                "--shadow-res {}: must be at most {MAX_SHADOW_RES}",
                self.render.shadow_res
            )));
        }
        let v = match self.light.dir {
            LightDir::Camera(v) | LightDir::World(v) => v,
        };
        if !v.is_finite() || v.length() == 0.0 {
            return Err(FileError::usage(
                "--light-camera/--light-world: the direction must be a non-zero vector",
            ));
        }
        for (name, x) in [
            ("--ambient", self.light.ambient),
            ("--diffuse", self.light.diffuse),
            ("--scattering", self.light.scattering),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(FileError::usage(format!(
                    "{name} {x}: must be a number ≥ 0"
                )));
            }
        }
        if self
            .render
            .background
            .iter()
            .any(|b| !(0.0..=1.0).contains(b))
        {
            return Err(FileError::usage(
                "--background r,g,b: each must lie in [0, 1]",
            ));
        }
        if let Some((lo, hi)) = self.range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(FileError::usage(format!(
                    "--range {lo},{hi}: needs finite lo < hi"
                )));
            }
        }
        Ok(())
    }

    /// The header of the scene's volume (dims, type, extent); an error
    /// about the file as a whole names the scene line that names it.
    pub fn read_header(&self) -> Result<Header> {
        if let Some(m) = &self.memory {
            return Ok(m.0.header());
        }
        tvr_volume::read_header(&self.volume).map_err(|e| self.traced(e, &self.volume, 0))
    }

    /// Voxels `[lo, hi)` of the scene's volume as stored (before
    /// `flipped`), reading no more of the file than the box needs; errors
    /// traced as [`Scene::read_header`]'s.
    pub fn read_box(&self, lo: [usize; 3], hi: [usize; 3]) -> Result<SubVolume> {
        if let Some(m) = &self.memory {
            return m.0.sub_volume(lo, hi);
        }
        tvr_volume::read_volume_box(&self.volume, lo, hi, &ReadOptions::default())
            .map_err(|e| self.traced(e, &self.volume, 0))
    }

    /// The voxels of [`Scene::read_box`]: the volume in memory itself
    /// when the box is all of it (no copy before the densities), else the
    /// box read.
    pub fn voxels(&self, lo: [usize; 3], hi: [usize; 3]) -> Result<Cow<'_, Volume>> {
        match &self.memory {
            Some(m) if lo == [0; 3] && hi == m.0.dims => Ok(Cow::Borrowed(&*m.0)),
            _ => Ok(Cow::Owned(self.read_box(lo, hi)?.volume)),
        }
    }

    /// The transfer function: the scene's curves, or the automatic one from
    /// the 256-bin density histogram `hist` gives (called only then).
    pub fn transfer_function(&self, hist: impl FnOnce() -> Vec<u64>) -> Result<TransferFunction> {
        Ok(match &self.transfer {
            TransferSource::Files(files) => {
                let mut curves = Vec::with_capacity(4);
                for (i, f) in files.iter().enumerate() {
                    curves.push(Curve::read(f).map_err(|e| self.traced(e, f, i + 1))?);
                }
                TransferFunction {
                    curves: curves.try_into().expect("four curves"),
                }
            }
            TransferSource::Inline(tf) => tf.clone(),
            TransferSource::Auto => TransferFunction::automatic(&hist()),
        })
    }

    /// The slice count in force for a volume of `dims` voxels: the scene's,
    /// else `⌈1.5·max(n)⌉`.
    pub fn slice_count(&self, dims: [usize; 3]) -> usize {
        let max_n = dims.iter().copied().max().unwrap_or(1);
        self.render
            .slices
            .unwrap_or_else(|| (1.5 * max_n as f64).ceil() as usize)
    }
}

/// The 256-bin histogram over `[0, 1]` of densities, the automatic transfer
/// function's input.
pub fn density_histogram(d: &[f32]) -> Vec<u64> {
    let mut hist = vec![0u64; 256];
    add_to_density_histogram(&mut hist, d);
    hist
}

/// Adds densities `d` to a 256-bin histogram made by [`density_histogram`].
pub fn add_to_density_histogram(hist: &mut [u64], d: &[f32]) {
    for &v in d {
        hist[tvr_volume::bin(v)] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str, text: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tvr-scene-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const CFG: &str =
        "v.volume\nR.curve\nG.curve\nB.curve\nA.curve\n300\n512\nflipped\nhalfvecdiv\n";

    #[test]
    fn seed_config_parses_relative_paths() {
        let p = tmp("a.cfg", CFG.as_bytes());
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.volume, p.parent().unwrap().join("v.volume"));
        assert!(s.flipped);
        assert_eq!(s.render.slices, Some(300));
        assert_eq!(s.render.shadow_res, 512);
        assert_eq!(s.render.decomposition, Decomposition::HalfVecDiv);
        match &s.transfer {
            TransferSource::Files(f) => assert!(f[3].ends_with("A.curve")),
            _ => panic!("curves expected"),
        }
    }

    #[test]
    fn seed_config_errors_name_line() {
        let cases = [
            (CFG.replace("300", "abc"), Some(6)),
            (CFG.replace("300", "0"), Some(6)),
            (CFG.replace("\n512", "\nx"), Some(7)),
            (CFG.replace("flipped", "flopped"), Some(8)),
            (CFG.replace("halfvecdiv", "slabdiv"), Some(9)),
            (CFG.replace("A.curve\n", ""), None),
            (String::new(), None),
        ];
        for (i, (text, line)) in cases.iter().enumerate() {
            let p = tmp(&format!("bad{i}.cfg"), text.as_bytes());
            let e = Scene::load(&p).unwrap_err();
            assert_eq!(e.path, p, "case {i}");
            assert_eq!(e.line, *line, "case {i}: {e}");
        }
        let p = tmp("bin.cfg", &[0u8, 159, 146, 150, 1, 2]);
        assert!(Scene::load(&p)
            .unwrap_err()
            .message
            .contains("not a text file"));
    }

    #[test]
    fn toml_scene_reads_every_section() {
        let text = r#"
volume = "v.nrrd"
flipped = true
range = [0, 100]
decomposition = "halfvecdiv"
[transfer]
red = [[0, 1]]
green = [[0, 0.5], [1, 1]]
blue = "B.curve"
alpha = [[0, 0], [1, 0.5]]
[camera]
width = 64
height = 48
azimuth = 30
elevation = 20
distance = 3
fov = 20
[light]
world = [0, 1, 0]
ambient = 0.2
diffuse = 0.8
scattering = 0.5
[render]
slices = 77
shadow_res = 128
background = [0.1, 0.2, 0.3]
threads = 1
backend = "gpu"
gpu = 1
"#;
        let dir = tmp("B.curve", b"0 0.25\n").parent().unwrap().to_path_buf();
        let p = tmp("s.toml", text.as_bytes());
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.volume, dir.join("v.nrrd"));
        assert!(s.flipped);
        assert_eq!(s.range, Some((0.0, 100.0)));
        assert_eq!(s.camera.width, 64);
        assert_eq!(s.camera.fov_y, 20.0);
        assert_eq!(s.light.dir, LightDir::World(DVec3::Y));
        assert_eq!(s.light.scattering, 0.5);
        assert_eq!(s.render.slices, Some(77));
        assert_eq!(s.render.background, [0.1, 0.2, 0.3]);
        assert_eq!(s.render.threads, Some(1));
        assert_eq!(s.render.backend, Backend::Gpu);
        assert_eq!(s.render.gpu, Some(1));
        match &s.transfer {
            TransferSource::Inline(tf) => assert_eq!(tf.eval(0.3)[2], 0.25),
            _ => panic!("inline curves expected"),
        }
    }

    #[test]
    fn toml_errors_name_line() {
        let p = tmp("bad.toml", b"volume = \"v.nrrd\"\n[camera]\nwidht = 3\n");
        let e = Scene::load(&p).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        let p = tmp(
            "bad2.toml",
            b"volume = \"v.nrrd\"\n[render]\nslices = \"many\"\n",
        );
        assert_eq!(Scene::load(&p).unwrap_err().line, Some(3));
        let p = tmp(
            "bad3.toml",
            b"volume = \"v.nrrd\"\n[render]\nslices = 10\nbackend = \"cuda\"\n",
        );
        let e = Scene::load(&p).unwrap_err();
        assert_eq!(e.line, Some(4), "{e}");
        assert!(e.message.contains("`cpu`, `gpu` or `auto`"), "{e}");
    }

    #[test]
    fn missing_files_are_traced_to_the_config_line() {
        let p = tmp(
            "trace.cfg",
            CFG.replace("v.volume", "nothere.volume").as_bytes(),
        );
        let e = Scene::load(&p).unwrap().read_header().unwrap_err();
        assert_eq!((e.path.clone(), e.line), (p.clone(), Some(1)), "{e}");
        assert!(e.message.contains("nothere.volume: no such file"), "{e}");
    }

    #[test]
    fn overrides_win_and_are_checked() {
        let mut s = Scene::for_volume("x.nrrd");
        let o = Overrides {
            width: Some(100),
            light: Some(LightDir::World(DVec3::new(1.0, 0.0, 0.0))),
            ..Default::default()
        };
        s.apply(&o).unwrap();
        assert_eq!(s.camera.width, 100);
        let zero = Overrides {
            shadow_res: Some(0),
            ..Default::default()
        };
        assert!(s.apply(&zero).unwrap_err().message.contains("--shadow-res"));
        let mut s = Scene::for_volume("x.nrrd");
        let o = Overrides {
            light: Some(LightDir::Camera(DVec3::ZERO)),
            ..Default::default()
        };
        assert!(s.apply(&o).is_err());
    }

    #[test]
    fn a_volume_in_memory_is_read_as_a_file() {
        let v = Volume::from_samples(
            [2, 2, 1],
            [1.0, 2.0, 1.0],
            tvr_volume::Samples::U8(vec![1, 2, 3, 4]),
            "array",
        )
        .unwrap();
        let s = Scene::for_memory(Arc::new(v));
        assert_eq!(s.read_header().unwrap().extent, [2.0, 4.0, 1.0]);
        assert!(matches!(
            s.voxels([0; 3], [2, 2, 1]).unwrap(),
            Cow::Borrowed(_)
        ));
        let b = s.voxels([0, 1, 0], [2, 2, 1]).unwrap();
        assert_eq!(b.samples, tvr_volume::Samples::U8(vec![3, 4]));
        assert_eq!(s, s.clone());
        assert!(s.read_box([0; 3], [3, 2, 1]).is_err());
    }

    #[test]
    fn camera_light_is_in_camera_frame() {
        let cam = Camera {
            azimuth: 90.0,
            ..Camera::default()
        };
        let l = Light {
            dir: LightDir::Camera(DVec3::Z),
            ..Light::default()
        };
        // Toward the viewer = toward the eye.
        assert!((l.world_dir(&cam) - cam.toward_eye()).length() < 1e-12);
    }
}
