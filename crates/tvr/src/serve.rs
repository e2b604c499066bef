//! `tvr serve SCENE`: the interactive viewer in a web browser. Rank 0 runs
//! the server (`tvr-server`) and prints the page's URL; every frame the page
//! asks for, rank 0 sends the frame's settings (camera, light, render
//! settings, the four curves, as a short `Vec<f32>`) to every other rank,
//! and all ranks render it together with the same distributed frame as
//! `tvr render`. The other ranks loop receiving settings and rendering
//! until rank 0 tells them to stop.

use crate::ranks::{self, RankData};
use crate::SceneFlags;
use std::io::Write;
use std::net::IpAddr;
use std::path::Path;
use tvr_composite::{Comm, Compositor};
use tvr_error::{FileError, Result};
use tvr_scene::{density_histogram, DVec3, LightDir, Scene, TransferSource};
use tvr_server::protocol::{DISTANCE_RANGE, MAX_SLICES, SHADOW_RES_RANGE};
use tvr_server::{Backend, Config, CurveStore, Info, Rendered, Request, Server, View};
use tvr_transfer::{Curve, TransferFunction};

/// First word of a settings message: render this frame.
const FRAME: f32 = 1.0;
/// First word of a settings message: the viewer is closing.
const STOP: f32 = 0.0;

/// Runs the viewer of the scene at `path` (flags override it) on
/// `bind:port` (port 0: a free one), over all ranks of `comm`.
pub fn run(
    path: &Path,
    flags: &SceneFlags,
    port: u16,
    bind: IpAddr,
    comm: &dyn Comm,
) -> Result<()> {
    let scene = crate::load_scene(path, flags)?;
    crate::set_threads(&scene);
    let mut data = ranks::prepare(&scene, comm)?;
    // Held voxels (ghosts at inner brick faces count twice: fine for a
    // display), summed over ranks.
    let mut histogram = density_histogram(&data.densities.data);
    comm.all_sum(&mut histogram);
    if comm.rank() != 0 {
        return follow(&scene, &mut data, comm, flags.compositor);
    }
    let view = start_view(&scene, &data)?;
    let files = match &scene.transfer {
        TransferSource::Files(p) => Some(p.clone()),
        _ => None,
    };
    let store = CurveStore::for_scene(&scene.path, files, data.transfer.clone());
    let info = Info {
        scene: scene
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        dims: data.full_dims,
        ranks: comm.size(),
        width: scene.camera.width,
        height: scene.camera.height,
        curve_files: tvr_server::file_names(store.paths()),
    };
    let config = Config {
        bind,
        port,
        token: None,
        info,
        view,
        curves: data.transfer.clone(),
        histogram,
        store,
        preview: Default::default(),
        handle_signals: comm.size() == 1,
    };
    let server = match Server::start(config) {
        Ok(s) => s,
        Err(e) => {
            stop_followers(comm);
            return Err(FileError::usage(format!(
                "cannot listen on {bind}:{port}: {e} (--port 0 picks a free port)"
            )));
        }
    };
    eprintln!(
        "tvr serve: {} ({} x {} x {} voxels) on {} rank(s); open the URL below; Ctrl-C stops",
        scene.path.display(),
        data.full_dims[0],
        data.full_dims[1],
        data.full_dims[2],
        comm.size()
    );
    println!("{}", server.url());
    let _ = std::io::stdout().flush();
    let mut root = Root {
        base: scene,
        data,
        comm,
        compositor: flags.compositor,
    };
    server.run(&mut root);
    stop_followers(comm);
    Ok(())
}

fn stop_followers(comm: &dyn Comm) {
    for r in 1..comm.size() {
        comm.send(&[STOP], r);
    }
}

/// The scene's camera, light and settings as the viewer's start view; the
/// light, when fixed in the world, becomes camera coordinates at the start
/// camera (the viewer's light moves with the camera).
fn start_view(scene: &Scene, data: &RankData) -> Result<View> {
    let light = match scene.light.dir {
        LightDir::Camera(v) => v,
        LightDir::World(v) => {
            let b = scene.camera.basis();
            let v = v.normalize();
            DVec3::new(v.dot(b.r), v.dot(b.u), -v.dot(b.f))
        }
    };
    let view = View {
        azimuth: scene.camera.azimuth,
        elevation: scene.camera.elevation,
        distance: scene
            .camera
            .distance
            .clamp(DISTANCE_RANGE.0, DISTANCE_RANGE.1),
        slices: data.slices.clamp(1, MAX_SLICES),
        shadow_res: scene
            .render
            .shadow_res
            .clamp(SHADOW_RES_RANGE.0, SHADOW_RES_RANGE.1),
        light: light.to_array(),
        ambient: scene.light.ambient,
        diffuse: scene.light.diffuse,
        scattering: scene.light.scattering,
        background: scene.render.background,
    };
    view.checked()
        .map_err(|e| FileError::usage(format!("the viewer cannot start with this scene: {e}")))
}

/// One frame's settings, as every rank decodes them.
#[derive(Debug, Clone, PartialEq)]
struct Settings {
    width: usize,
    height: usize,
    view: View,
    curves: TransferFunction,
}

/// `[FRAME, w, h, az, el, d, slices, shadow, lx, ly, lz, ka, kd, s, r, g, b,
/// then per curve its point count and the points' x, y]`.
fn encode(r: &Request) -> Vec<f32> {
    let v = &r.view;
    let mut out = vec![
        FRAME,
        r.width as f32,
        r.height as f32,
        v.azimuth as f32,
        v.elevation as f32,
        v.distance as f32,
        v.slices as f32,
        v.shadow_res as f32,
    ];
    out.extend(v.light.iter().map(|&x| x as f32));
    out.extend([v.ambient as f32, v.diffuse as f32, v.scattering as f32]);
    out.extend(v.background.iter().map(|&x| x as f32));
    for c in &r.curves.curves {
        out.push(c.points().len() as f32);
        for &(x, y) in c.points() {
            out.extend([x as f32, y as f32]);
        }
    }
    out
}

fn decode(m: &[f32]) -> Option<Settings> {
    if m.first() != Some(&FRAME) || m.len() < 17 {
        return None;
    }
    let f = |i: usize| m[i] as f64;
    let view = View {
        azimuth: f(3),
        elevation: f(4),
        distance: f(5),
        slices: m[6] as usize,
        shadow_res: m[7] as usize,
        light: [f(8), f(9), f(10)],
        ambient: f(11),
        diffuse: f(12),
        scattering: f(13),
        background: [f(14), f(15), f(16)],
    };
    let mut at = 17;
    let mut curves = Vec::with_capacity(4);
    for _ in 0..4 {
        let n = *m.get(at)? as usize;
        let pts = m.get(at + 1..at + 1 + 2 * n)?;
        curves.push(Curve::new(pts.chunks(2).map(|p| (p[0] as f64, p[1] as f64)).collect()).ok()?);
        at += 1 + 2 * n;
    }
    let [r, g, b, a]: [Curve; 4] = curves.try_into().ok()?;
    Some(Settings {
        width: m[1] as usize,
        height: m[2] as usize,
        view,
        curves: TransferFunction {
            curves: [r, g, b, a],
        },
    })
}

/// The scene of one frame; sets the curves and slice count in `data`.
fn apply(s: &Settings, base: &Scene, data: &mut RankData) -> Result<Scene> {
    let mut scene = base.clone();
    let v = &s.view;
    scene.camera.width = s.width;
    scene.camera.height = s.height;
    scene.camera.azimuth = v.azimuth;
    scene.camera.elevation = v.elevation;
    scene.camera.distance = v.distance;
    scene.render.slices = Some(v.slices);
    scene.render.shadow_res = v.shadow_res;
    scene.render.background = v.background;
    scene.light.dir = LightDir::Camera(DVec3::from(v.light));
    scene.light.ambient = v.ambient;
    scene.light.diffuse = v.diffuse;
    scene.light.scattering = v.scattering;
    scene.validate()?;
    data.slices = v.slices;
    data.transfer = s.curves.clone();
    Ok(scene)
}

/// Rank 0's renderer: broadcasts each frame's settings, then renders its
/// part and gets the composited image.
struct Root<'a> {
    base: Scene,
    data: RankData,
    comm: &'a dyn Comm,
    compositor: Compositor,
}

impl Backend for Root<'_> {
    fn render(&mut self, r: &Request) -> std::result::Result<Rendered, String> {
        let msg = encode(r);
        // Rank 0 renders what the others decode, to the last bit.
        let s = decode(&msg).ok_or("the frame's settings do not encode")?;
        let scene = apply(&s, &self.base, &mut self.data).map_err(|e| e.to_string())?;
        for to in 1..self.comm.size() {
            self.comm.send(&msg, to);
        }
        let (img, st) = ranks::frame(&scene, &self.data, self.comm, self.compositor);
        let mine = [st.pass1_ms + st.pass2_ms, st.pass3_ms];
        let all = self
            .comm
            .gather(&mine)
            .unwrap_or_else(|| vec![mine.to_vec()]);
        let slowest = |i: usize| all.iter().map(|t| t[i]).fold(0.0, f64::max);
        let img = img.ok_or("rank 0 got no image")?;
        Ok(Rendered {
            rgb: img.to_rgb8(scene.render.background),
            render_ms: slowest(0),
            composite_ms: slowest(1),
            ranks: self.comm.size(),
        })
    }
}

/// Ranks other than 0: render each frame rank 0 sends until it says stop.
fn follow(
    base: &Scene,
    data: &mut RankData,
    comm: &dyn Comm,
    compositor: Compositor,
) -> Result<()> {
    loop {
        let msg = comm.recv(0);
        if msg.first() != Some(&FRAME) {
            return Ok(());
        }
        let s =
            decode(&msg).ok_or_else(|| FileError::usage("a frame's settings did not decode"))?;
        let scene = apply(&s, base, data)?;
        let (_, st) = ranks::frame(&scene, data, comm, compositor);
        comm.gather(&[st.pass1_ms + st.pass2_ms, st.pass3_ms]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_server::Quality;

    fn request() -> Request {
        Request {
            quality: Quality::Preview,
            width: 256,
            height: 128,
            view: View {
                azimuth: 33.25,
                elevation: -12.5,
                distance: 1.75,
                slices: 75,
                shadow_res: 256,
                light: [-0.4, 0.6, 1.0],
                ambient: 0.25,
                diffuse: 0.75,
                scattering: 0.5,
                background: [0.0, 0.5, 1.0],
            },
            curves: TransferFunction {
                curves: [
                    Curve::constant(1.0),
                    Curve::new(vec![(0.0, 0.0), (0.5, 1.0)]).unwrap(),
                    Curve::new(vec![(0.25, 0.5), (0.5, 0.25), (1.0, 0.0)]).unwrap(),
                    Curve::new(vec![(0.125, 0.0), (0.75, 0.5)]).unwrap(),
                ],
            },
        }
    }

    #[test]
    fn settings_round_trip_through_f32() {
        let r = request();
        let s = decode(&encode(&r)).unwrap();
        assert_eq!((s.width, s.height), (256, 128));
        // These values are exact in f32.
        assert_eq!(s.view, r.view.clone().with_light_f32());
        assert_eq!(s.curves, r.curves);
    }

    #[test]
    fn truncated_or_stop_messages_do_not_decode() {
        let m = encode(&request());
        assert!(decode(&m[..m.len() - 1]).is_none());
        assert!(decode(&[STOP]).is_none());
        assert!(decode(&[]).is_none());
    }

    trait LightF32 {
        fn with_light_f32(self) -> Self;
    }
    impl LightF32 for View {
        fn with_light_f32(mut self) -> View {
            self.light = self.light.map(|x| x as f32 as f64);
            self
        }
    }
}
