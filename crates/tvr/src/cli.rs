//! The command line's definitions (clap): the commands, and the scene
//! flags every rendering command takes, turned into scene overrides.

use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use tvr_composite::Compositor;
use tvr_error::Result;
use tvr_scene::{Backend, DVec3, Decomposition, LightDir, Overrides, Scene, Up, VoxelLayout};

#[derive(Parser)]
#[command(
    name = "tvr",
    version,
    about = "translucentvr: volumes with volumetric shadows and translucency by half-angle slicing"
)]
pub struct Cli {
    #[command(subcommand)]
    /// The command to run.
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Render a scene to a PNG or NPY file (or an orbit of frames).
    Render {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Output file (.png or .npy); with --orbit, a folder.
        #[arg(short, long)]
        output: PathBuf,
        /// Write N frames around the azimuth into the output folder.
        #[arg(long, value_name = "N")]
        orbit: Option<usize>,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Print a volume's dims, voxel type, spacing, stored min/max/mean and histogram.
    Info {
        /// A volume file.
        volume: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Time N frames orbiting the volume; print the median frame rate.
    Bench {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Number of frames.
        #[arg(long, default_value_t = 20)]
        frames: usize,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Also measure this machine's trilinear-sampling ceiling (in cache
        /// and from memory) and quote the renderer as a fraction of it.
        #[arg(long)]
        ceiling: bool,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Serve the interactive viewer to a web browser; prints its URL.
    Serve {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Port to listen on (0: any free port).
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1")]
        bind: std::net::IpAddr,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Render the built-in procedural volume (needs no files).
    Demo {
        /// Output file (.png or .npy).
        #[arg(short, long, default_value = "demo.png")]
        output: PathBuf,
        #[command(flatten)]
        flags: SceneFlags,
    },
}

/// `n` comma-separated finite numbers, or a message saying what was found.
fn numbers(s: &str, n: usize, what: &str) -> std::result::Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{p}` is not a finite number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    if v.len() != n {
        return Err(format!("expected {n} numbers {what}, found `{s}`"));
    }
    Ok(v)
}

fn vec3(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = numbers(s, 3, "x,y,z")?;
    Ok([v[0], v[1], v[2]])
}

fn pair(s: &str) -> std::result::Result<(f64, f64), String> {
    let v = numbers(s, 2, "lo,hi")?;
    Ok((v[0], v[1]))
}

fn decomposition(s: &str) -> std::result::Result<Decomposition, String> {
    Decomposition::parse(s)
}

/// The settings every rendering command takes; they override the scene file.
#[derive(Args, Clone)]
pub struct SceneFlags {
    /// Image width in pixels [default: 512].
    #[arg(long)]
    width: Option<usize>,
    /// Image height in pixels [default: 512].
    #[arg(long)]
    height: Option<usize>,
    /// Camera azimuth in degrees; 0 looks down −z [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    azimuth: Option<f64>,
    /// Camera elevation in degrees, within ±89.9 [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    elevation: Option<f64>,
    /// Camera distance from the volume's centre [default: 2.5].
    #[arg(long)]
    distance: Option<f64>,
    /// Vertical field of view in degrees [default: 30].
    #[arg(long)]
    fov: Option<f64>,
    /// Number of slices [default: ⌈1.5·max dim⌉, or the config's].
    #[arg(long)]
    slices: Option<usize>,
    /// The axis the orbit turns about and the view keeps up: +x, -x, +y, -y, +z or -z
    /// (CT and MRI volumes usually have the body's long axis on z) [default: +y].
    #[arg(long, value_parser = Up::parse, allow_hyphen_values = true)]
    up: Option<Up>,
    /// Light-buffer (shadow-map) resolution [default: 512, or the config's].
    #[arg(long = "shadow-res")]
    shadow_res: Option<usize>,
    /// Direction toward the light in camera coordinates [default: -0.4,0.6,1].
    #[arg(long = "light-camera", value_parser = vec3, value_name = "X,Y,Z", allow_hyphen_values = true, conflicts_with = "light_world")]
    light_camera: Option<[f64; 3]>,
    /// Direction toward the light in world coordinates.
    #[arg(long = "light-world", value_parser = vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    light_world: Option<[f64; 3]>,
    /// k_a, the unshadowed part of each sample's colour [default: 0].
    #[arg(long)]
    ambient: Option<f64>,
    /// k_d, the shadowed part [default: 1].
    #[arg(long)]
    diffuse: Option<f64>,
    /// Background colour [default: 0,0,0].
    #[arg(long, value_parser = vec3, value_name = "R,G,B")]
    background: Option<[f64; 3]>,
    /// Forward-scattering strength s (0: off) [default: 0].
    #[arg(long)]
    scattering: Option<f64>,
    /// Normalisation range in stored units [default: 0..255 for 8-bit, else the data's min..max].
    #[arg(long, value_parser = pair, value_name = "LO,HI", allow_hyphen_values = true)]
    range: Option<(f64, f64)>,
    /// Worker threads (0: all cores) [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// objdiv, halfvecdiv or auto (for distributed runs) [default: the config's, else objdiv].
    #[arg(long, value_parser = decomposition)]
    decomposition: Option<Decomposition>,
    /// The renderer: cpu, gpu (any adapter, a software one too) or auto (a
    /// hardware GPU when there is one, else the CPU) [default: the scene's, else auto].
    #[arg(long, value_parser = Backend::parse)]
    backend: Option<Backend>,
    /// The GPU adapter, an index of the machine's Vulkan adapters [default:
    /// the rank's local index modulo the hardware GPUs].
    #[arg(long, value_name = "N")]
    gpu: Option<usize>,
    /// How the CPU renderer keeps the voxels: bricks (faster), rows (the
    /// stored bytes only: 1 a voxel for 8-bit data, 2 for 16-bit, 5–20 %
    /// slower frames) or auto (bricks unless they would pass 2 bytes a
    /// voxel) [default: the scene's, else auto].
    #[arg(long, value_parser = VoxelLayout::parse)]
    voxel_layout: Option<VoxelLayout>,
    /// Pass-3 compositing over ranks: direct, radixk or reduce.
    #[arg(long, value_parser = Compositor::parse, default_value = "direct")]
    pub compositor: Compositor,
}

impl SceneFlags {
    /// The flags as overrides of the scene file (an elevation beyond the
    /// limit is clamped, with a warning).
    pub fn overrides(&self) -> Overrides {
        let mut o = self.unclamped();
        if let Some(w) = o.clamp_elevation() {
            eprintln!("tvr: warning: {w}");
        }
        o
    }

    fn unclamped(&self) -> Overrides {
        Overrides {
            width: self.width,
            height: self.height,
            azimuth: self.azimuth,
            elevation: self.elevation,
            distance: self.distance,
            fov: self.fov,
            up: self.up,
            slices: self.slices,
            shadow_res: self.shadow_res,
            light: match (self.light_camera, self.light_world) {
                (Some(v), _) => Some(LightDir::Camera(DVec3::from(v))),
                (None, Some(v)) => Some(LightDir::World(DVec3::from(v))),
                _ => None,
            },
            ambient: self.ambient,
            diffuse: self.diffuse,
            background: self.background,
            scattering: self.scattering,
            range: self.range,
            threads: self.threads,
            decomposition: self.decomposition,
            backend: self.backend,
            voxel_layout: self.voxel_layout,
            gpu: self.gpu,
        }
    }
}

/// Loads a scene file and applies the flags.
pub fn load_scene(path: &Path, flags: &SceneFlags) -> Result<Scene> {
    let mut scene = Scene::load(path)?;
    scene.apply(&flags.overrides())?;
    Ok(scene)
}
