//! `tvr serve SCENE`: the interactive viewer in a web browser. Rank 0 runs
//! the server (`tvr-server`) and prints the page's URL; every frame the page
//! asks for, rank 0 sends the frame's settings (image size, camera, light,
//! render settings and the four curves, as a JSON [`ToFollowers`] message)
//! to every other rank, and all ranks render it together with the same
//! distributed frame as `tvr render`. The other ranks loop receiving
//! settings and rendering until rank 0 tells them to stop.

use crate::cli::{load_scene, SceneFlags};
use crate::start;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::net::IpAddr;
use std::path::Path;
use tvr_composite::{Comm, Compositor};
use tvr_error::{FileError, Result};
use tvr_frame::{all_gather_f64, RankData};
use tvr_scene::{DVec3, LightDir, Scene, TransferSource, Up};
use tvr_server::protocol::{
    curves_from_json, curves_json, CurvesJson, DISTANCE_RANGE, MAX_SLICES, SHADOW_RES_RANGE,
};
use tvr_server::{Backend, Config, CurveStore, Info, Rendered, Request, Server, View};
use tvr_transfer::TransferFunction;

/// What rank 0 sends the other ranks of a viewer, as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
enum ToFollowers {
    /// Render this frame with rank 0.
    Frame {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
        /// Camera, light and settings (boxed: a stop is a few bytes).
        view: Box<View>,
        /// The four curves.
        curves: CurvesJson,
    },
    /// The viewer is closing.
    Stop,
}

/// Runs the viewer of the scene at `path` (flags override it) on
/// `bind:port` (port 0: a free one), over all ranks of `comm`.
pub fn run(
    path: &Path,
    flags: &SceneFlags,
    port: u16,
    bind: IpAddr,
    comm: &dyn Comm,
) -> Result<()> {
    let scene = load_scene(path, flags)?;
    let (renderer, mut data) = start::start(&scene, comm)?;
    // The whole volume's densities (each rank's owned voxels, summed).
    let histogram = data.histogram.clone();
    if comm.rank() != 0 {
        return follow(&scene, &mut data, &renderer, comm, flags.compositor);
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
        dims: data.held.global,
        ranks: comm.size(),
        width: scene.camera.width,
        height: scene.camera.height,
        curve_files: tvr_server::file_names(store.paths()),
        backend: renderer.describe(),
        orientation: match &scene.orientation {
            Some(o) => format!("{} up {}", o.code(), scene.camera.up.name()),
            None => format!("up {}", scene.camera.up.name()),
        },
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
        // The GPU backend drags at full quality while a full frame takes
        // at most 40 ms (25 frames a second); the CPU previews.
        preview: tvr_server::PreviewPolicy {
            full_when_under_ms: renderer.gpu().map(|_| 40.0),
            ..Default::default()
        },
        handle_signals: comm.size() == 1,
        // One process abandons a frame for newer input; under mpirun the
        // other ranks could not be told mid-frame, so every frame ends.
        cancel: (comm.size() == 1).then(|| tvr_server::CancelHook {
            cancel: std::sync::Arc::new(tvr_frame::cancel_frame),
            clear: std::sync::Arc::new(tvr_frame::clear_cancel),
        }),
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
        data.held.global[0],
        data.held.global[1],
        data.held.global[2],
        comm.size()
    );
    println!("{}", server.url());
    let _ = std::io::stdout().flush();
    let mut root = Root {
        base: scene,
        data,
        renderer,
        comm,
        compositor: flags.compositor,
    };
    server.run(&mut root);
    stop_followers(comm);
    Ok(())
}

fn stop_followers(comm: &dyn Comm) {
    let stop = encode_message(&ToFollowers::Stop);
    for r in 1..comm.size() {
        comm.send(&stop, r);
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
        up: scene.camera.up.name().to_string(),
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

fn encode_message(m: &ToFollowers) -> Vec<u8> {
    serde_json::to_vec(m).expect("JSON of plain values")
}

/// The frame message of a request.
fn encode(r: &Request) -> Vec<u8> {
    encode_message(&ToFollowers::Frame {
        width: r.width,
        height: r.height,
        view: Box::new(r.view.clone()),
        curves: curves_json(&r.curves),
    })
}

/// The settings of a frame message; `None` for a stop, or for bytes that
/// are not a frame message (an error: the ranks run one program).
fn decode(m: &[u8]) -> Option<Settings> {
    match serde_json::from_slice(m).ok()? {
        ToFollowers::Frame {
            width,
            height,
            view,
            curves,
        } => Some(Settings {
            width,
            height,
            view: *view,
            curves: curves_from_json(&curves).ok()?,
        }),
        ToFollowers::Stop => None,
    }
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
    let up = Up::parse(&v.up).map_err(FileError::usage)?;
    // The file's front (its anterior) holds while its up does.
    if up != base.camera.up {
        scene.camera.front = None;
    }
    scene.camera.up = up;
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
    renderer: start::Renderer,
    comm: &'a dyn Comm,
    compositor: Compositor,
}

impl Backend for Root<'_> {
    fn render(&mut self, r: &Request) -> std::result::Result<Option<Rendered>, String> {
        // (The server has armed the cancel switch for this frame.)
        let msg = encode(r);
        // Rank 0 renders what the others decode, to the last bit.
        let s = decode(&msg).ok_or("the frame's settings do not encode")?;
        let scene = apply(&s, &self.base, &mut self.data).map_err(|e| e.to_string())?;
        for to in 1..self.comm.size() {
            self.comm.send(&msg, to);
        }
        let (img, st) = tvr_frame::frame(
            &scene,
            &self.data,
            &self.renderer,
            self.comm,
            self.compositor,
        );
        let all = all_gather_f64(self.comm, &[st.pass1_ms + st.pass2_ms, st.pass3_ms]);
        let slowest = |i: usize| all.iter().map(|t| t[i]).fold(0.0, f64::max);
        if tvr_frame::frame_cancelled() {
            return Ok(None);
        }
        let img = img.ok_or("rank 0 got no image")?;
        Ok(Some(Rendered {
            rgb: img.to_rgb8(scene.render.background),
            render_ms: slowest(0),
            composite_ms: slowest(1),
            ranks: self.comm.size(),
        }))
    }
}

/// Ranks other than 0: render each frame rank 0 sends until it says stop.
fn follow(
    base: &Scene,
    data: &mut RankData,
    renderer: &start::Renderer,
    comm: &dyn Comm,
    compositor: Compositor,
) -> Result<()> {
    loop {
        let msg = comm.recv(0);
        let Some(s) = decode(&msg) else {
            return match serde_json::from_slice(&msg) {
                Ok(ToFollowers::Stop) => Ok(()),
                _ => Err(FileError::usage("a frame's settings did not decode")),
            };
        };
        let scene = apply(&s, base, data)?;
        let (_, st) = tvr_frame::frame(&scene, data, renderer, comm, compositor);
        all_gather_f64(comm, &[st.pass1_ms + st.pass2_ms, st.pass3_ms]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_server::Quality;
    use tvr_transfer::Curve;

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
                up: "+z".into(),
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
    fn settings_round_trip_exactly() {
        let r = request();
        let s = decode(&encode(&r)).unwrap();
        assert_eq!((s.width, s.height), (256, 128));
        assert_eq!(s.view, r.view);
        assert_eq!(s.curves, r.curves);
    }

    #[test]
    fn truncated_or_stop_messages_do_not_decode() {
        let m = encode(&request());
        assert!(decode(&m[..m.len() - 1]).is_none());
        assert!(decode(&encode_message(&ToFollowers::Stop)).is_none());
        assert!(decode(&[]).is_none());
    }
}
