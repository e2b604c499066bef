//! TOML scene files: every setting of a scene in one file (schema in the
//! README). Relative paths are relative to the scene file.

use crate::{Backend, Decomposition, LightDir, Overrides, Scene, TransferSource, VoxelLayout};
use glam::DVec3;
use serde::Deserialize;
use std::path::Path;
use tvr_error::{FileError, Result};
use tvr_transfer::{Curve, TransferFunction, CHANNELS};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    volume: String,
    #[serde(default)]
    flipped: bool,
    range: Option<[f64; 2]>,
    decomposition: Option<String>,
    transfer: Option<Transfer>,
    #[serde(default)]
    camera: CameraT,
    #[serde(default)]
    light: LightT,
    #[serde(default)]
    render: RenderT,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Transfer {
    red: CurveT,
    green: CurveT,
    blue: CurveT,
    alpha: CurveT,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum CurveT {
    File(String),
    Points(Vec<[f64; 2]>),
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct CameraT {
    width: Option<usize>,
    height: Option<usize>,
    azimuth: Option<f64>,
    elevation: Option<f64>,
    distance: Option<f64>,
    fov: Option<f64>,
    up: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LightT {
    camera: Option<[f64; 3]>,
    world: Option<[f64; 3]>,
    ambient: Option<f64>,
    diffuse: Option<f64>,
    scattering: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RenderT {
    slices: Option<usize>,
    shadow_res: Option<usize>,
    background: Option<[f64; 3]>,
    threads: Option<usize>,
    backend: Option<String>,
    gpu: Option<usize>,
    voxel_layout: Option<String>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Parses a TOML scene at `path`.
pub fn parse(text: &str, path: &Path) -> Result<Scene> {
    let file: File = toml::from_str(text).map_err(|e| {
        let msg = e.message().to_string();
        match e.span() {
            Some(span) => FileError::at_line(path, line_of(text, span.start), msg),
            None => FileError::new(path, msg),
        }
    })?;
    // Where a key sits, for messages about its value.
    let key_line = |key: &str| -> Option<usize> {
        text.lines()
            .position(|l| l.trim_start().starts_with(key))
            .map(|n| n + 1)
    };
    let err = |key: &str, msg: String| match key_line(key) {
        Some(l) => FileError::at_line(path, l, msg),
        None => FileError::new(path, msg),
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut scene = Scene::for_volume(dir.join(&file.volume));
    scene.path = path.to_path_buf();
    scene.flipped = file.flipped;
    scene.range = file.range.map(|[a, b]| (a, b));
    if let Some(d) = &file.decomposition {
        scene.render.decomposition =
            Decomposition::parse(d).map_err(|m| err("decomposition", m))?;
    }
    if let Some(t) = file.transfer {
        let all = [t.red, t.green, t.blue, t.alpha];
        if all.iter().all(|c| matches!(c, CurveT::File(_))) {
            let p = all.map(|c| match c {
                CurveT::File(s) => dir.join(s),
                CurveT::Points(_) => unreachable!(),
            });
            scene.transfer = TransferSource::Files(p);
        } else {
            let mut curves = Vec::new();
            for (c, name) in all.into_iter().zip(CHANNELS) {
                let key = name.to_lowercase();
                curves.push(match c {
                    CurveT::File(s) => Curve::read(&dir.join(s))?,
                    CurveT::Points(p) => Curve::new(p.iter().map(|&[x, y]| (x, y)).collect())
                        .map_err(|m| err(&key, format!("transfer.{key}: {m}")))?,
                });
            }
            let curves: [Curve; 4] = curves.try_into().expect("four curves");
            scene.transfer = TransferSource::Inline(TransferFunction { curves });
        }
    }
    let (ct, l, r) = (&file.camera, &file.light, &file.render);
    let light = match (l.camera, l.world) {
        (Some(_), Some(_)) => {
            return Err(err(
                "world",
                "light: give `camera` or `world`, not both".into(),
            ))
        }
        (Some(v), None) => Some(LightDir::Camera(DVec3::from(v))),
        (None, Some(v)) => Some(LightDir::World(DVec3::from(v))),
        (None, None) => None,
    };
    // The file's settings are overrides of the defaults, as flags are of
    // the file.
    let settings = Overrides {
        width: ct.width,
        height: ct.height,
        azimuth: ct.azimuth,
        elevation: ct.elevation,
        distance: ct.distance,
        fov: ct.fov,
        up: match &ct.up {
            Some(u) => Some(crate::Up::parse(u).map_err(|m| err("up", m))?),
            None => None,
        },
        slices: r.slices,
        shadow_res: r.shadow_res,
        light,
        ambient: l.ambient,
        diffuse: l.diffuse,
        background: r.background,
        scattering: l.scattering,
        range: None,
        threads: r.threads,
        decomposition: None,
        backend: match &r.backend {
            Some(b) => Some(Backend::parse(b).map_err(|m| err("backend", m))?),
            None => None,
        },
        gpu: r.gpu,
        voxel_layout: match &r.voxel_layout {
            Some(v) => Some(VoxelLayout::parse(v).map_err(|m| err("voxel_layout", m))?),
            None => None,
        },
    };
    scene.apply(&settings).map_err(|e| {
        // The settings' messages name the flag; a file's name its key.
        const KEYS: [(&str, &str); 14] = [
            ("--width", "width"),
            ("--height", "height"),
            ("--azimuth", "azimuth"),
            ("--elevation", "elevation"),
            ("--distance", "distance"),
            ("--fov", "fov"),
            ("--slices", "slices"),
            ("--shadow-res", "shadow_res"),
            ("--light-camera/--light-world", "camera/world"),
            ("--ambient", "ambient"),
            ("--diffuse", "diffuse"),
            ("--scattering", "scattering"),
            ("--background", "background"),
            ("--threads", "threads"),
        ];
        let found = KEYS.iter().find(|(flag, _)| e.message.starts_with(flag));
        match found {
            Some(&(flag, key)) => {
                let msg = format!("{key}{}", &e.message[flag.len()..]);
                let first = key.split('/').next().unwrap_or(key);
                err(first, msg)
            }
            None => FileError::new(path, e.message),
        }
    })?;
    Ok(scene)
}
