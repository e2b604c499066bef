//! The viewer's messages: what the page sends (JSON text), what the server
//! answers (JSON text), and the binary frame messages. Every message from
//! the page is bounded in size and checked field by field; anything else
//! is rejected with a reason (logged by the caller, then ignored).

use serde::{Deserialize, Serialize};
use tvr_transfer::{Curve, TransferFunction};

/// The largest message the page may send, in bytes.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;
/// The most control points one curve may have.
pub const MAX_POINTS: usize = 256;
/// The largest slice count the page may ask for.
pub const MAX_SLICES: usize = 8192;
/// Light-buffer resolutions the page may ask for.
pub const SHADOW_RES_RANGE: (usize, usize) = (16, 4096);
/// Camera distances the page may ask for.
pub const DISTANCE_RANGE: (f64, f64) = (0.05, 50.0);
/// The highest elevation, degrees (docs/design.md: the viewer stops at ±89.9°).
pub const MAX_ELEVATION: f64 = 89.9;

/// What the page controls: the camera orbit, the light relative to the
/// camera, and the render settings. The image size is the server's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    /// Orbit azimuth, degrees.
    pub azimuth: f64,
    /// Orbit elevation, degrees, within ±[`MAX_ELEVATION`].
    pub elevation: f64,
    /// Eye distance from the volume's centre.
    pub distance: f64,
    /// Slice count at full quality.
    pub slices: usize,
    /// Light-buffer resolution at full quality.
    pub shadow_res: usize,
    /// Direction toward the light in camera coordinates (`+x` right, `+y`
    /// up, `+z` toward the viewer); any non-zero length.
    pub light: [f64; 3],
    /// `k_a`.
    pub ambient: f64,
    /// `k_d`.
    pub diffuse: f64,
    /// Forward-scattering strength (0: off).
    pub scattering: f64,
    /// Background colour in `[0, 1]`.
    pub background: [f64; 3],
    /// The axis the orbit turns about and the view keeps up: `+x`, `-x`,
    /// `+y`, `-y`, `+z` or `-z` (a page that does not say keeps `+y`).
    #[serde(default = "default_up")]
    pub up: String,
}

/// The view-up axes the viewer offers.
pub const UP_AXES: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

fn default_up() -> String {
    "+y".into()
}

impl View {
    /// The view with the elevation clamped to ±89.9° and the distance to
    /// [`DISTANCE_RANGE`], or why it cannot be used.
    pub fn checked(mut self) -> Result<View, String> {
        if !UP_AXES.contains(&self.up.as_str()) {
            return Err(format!(
                "view up `{}` is not one of {}",
                self.up.chars().take(20).collect::<String>(),
                UP_AXES.join(" ")
            ));
        }
        let finite = [
            self.azimuth,
            self.elevation,
            self.distance,
            self.ambient,
            self.diffuse,
            self.scattering,
        ]
        .iter()
        .chain(&self.light)
        .chain(&self.background)
        .all(|v| v.is_finite());
        if !finite {
            return Err("a view value is not a finite number".into());
        }
        self.azimuth = self.azimuth.rem_euclid(360.0);
        self.elevation = self.elevation.clamp(-MAX_ELEVATION, MAX_ELEVATION);
        self.distance = self.distance.clamp(DISTANCE_RANGE.0, DISTANCE_RANGE.1);
        if !(1..=MAX_SLICES).contains(&self.slices) {
            return Err(format!("slices {} outside 1..={MAX_SLICES}", self.slices));
        }
        let (lo, hi) = SHADOW_RES_RANGE;
        if !(lo..=hi).contains(&self.shadow_res) {
            return Err(format!(
                "shadow_res {} outside {lo}..={hi}",
                self.shadow_res
            ));
        }
        let norm = self.light.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-9 {
            return Err("the light direction is a zero vector".into());
        }
        for (name, v) in [
            ("ambient", self.ambient),
            ("diffuse", self.diffuse),
            ("scattering", self.scattering),
        ] {
            if !(0.0..=10.0).contains(&v) {
                return Err(format!("{name} {v} outside [0, 10]"));
            }
        }
        if self.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err("a background component lies outside [0, 1]".into());
        }
        Ok(self)
    }
}

/// The four curves as JSON: `[[[x, y], …], …]`, R, G, B, A.
pub type CurvesJson = [Vec<[f64; 2]>; 4];

/// Curves as JSON.
pub fn curves_json(tf: &TransferFunction) -> CurvesJson {
    std::array::from_fn(|c| tf.curves[c].points().iter().map(|&(x, y)| [x, y]).collect())
}

/// The transfer function the JSON curves describe, or why not (each
/// curve: 1 to [`MAX_POINTS`] points, `x` strictly increasing, all in
/// `[0, 1]`).
pub fn curves_from_json(c: &CurvesJson) -> Result<TransferFunction, String> {
    let names = tvr_transfer::CHANNELS;
    let mut out = Vec::with_capacity(4);
    for (i, pts) in c.iter().enumerate() {
        if pts.len() > MAX_POINTS {
            return Err(format!(
                "{} curve has {} points, more than {MAX_POINTS}",
                names[i],
                pts.len()
            ));
        }
        let curve = Curve::new(pts.iter().map(|p| (p[0], p[1])).collect())
            .map_err(|e| format!("{} curve: {e}", names[i]))?;
        out.push(curve);
    }
    let [r, g, b, a]: [Curve; 4] = out.try_into().expect("four curves");
    Ok(TransferFunction {
        curves: [r, g, b, a],
    })
}

/// A message from the page.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum ClientMessage {
    /// Render this view with these curves; `preview` while input goes on.
    View {
        /// The page's own number of this input, echoed in the frame.
        seq: u64,
        /// Reduced quality (the server renders full quality once input
        /// stops).
        preview: bool,
        /// The camera, light and settings.
        view: View,
        /// The four curves, when this page edited them (they are shared by
        /// every viewer); absent, the shared curves are used.
        #[serde(default)]
        curves: Option<CurvesJson>,
    },
    /// Save these curves into the scene's curve files (`P`).
    Save {
        /// The four curves.
        curves: CurvesJson,
    },
    /// Send back the last saved curves (`L`); no fields (a struct variant,
    /// so that unknown fields are refused).
    Load {},
}

/// A checked message from the page.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Render.
    Render {
        /// The page's number of this input.
        seq: u64,
        /// Reduced quality.
        preview: bool,
        /// The checked view.
        view: View,
        /// The checked curves, when the page edited them.
        curves: Option<TransferFunction>,
    },
    /// Save curves.
    Save(TransferFunction),
    /// Load the last saved curves.
    Load,
}

/// Parses and checks one text message from the page.
pub fn parse_command(text: &str) -> Result<Command, String> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(format!(
            "message of {} bytes, more than {MAX_MESSAGE_BYTES}",
            text.len()
        ));
    }
    let msg: ClientMessage = serde_json::from_str(text).map_err(|e| e.to_string())?;
    Ok(match msg {
        ClientMessage::View {
            seq,
            preview,
            view,
            curves,
        } => Command::Render {
            seq,
            preview,
            view: view.checked()?,
            curves: curves.as_ref().map(curves_from_json).transpose()?,
        },
        ClientMessage::Save { curves } => Command::Save(curves_from_json(&curves)?),
        ClientMessage::Load {} => Command::Load,
    })
}

/// Facts about the scene the page shows.
#[derive(Debug, Clone, Serialize)]
pub struct Info {
    /// The scene file's name.
    pub scene: String,
    /// Voxels of the volume.
    pub dims: [usize; 3],
    /// MPI ranks rendering.
    pub ranks: usize,
    /// Full-quality image size.
    pub width: usize,
    /// Full-quality image size.
    pub height: usize,
    /// The curve files `P` writes (names only).
    pub curve_files: Vec<String>,
    /// The renderer: `cpu`, or `gpu: <adapter> (<type>)`.
    pub backend: String,
    /// The orientation the volume's file declares and the up axis it
    /// gives (`LPS up +z`), or the up axis alone (`up +y`).
    pub orientation: String,
}

/// A message to the page.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ServerMessage<'a> {
    /// The first message: the scene, the current view and curves, and the
    /// volume's 256-bin density histogram.
    Hello {
        /// Facts about the scene.
        info: &'a Info,
        /// The view now in force.
        view: &'a View,
        /// The curves now in force.
        curves: CurvesJson,
        /// Counts of densities in 256 equal bins over `[0, 1]`.
        histogram: &'a [u64],
        /// Reduced-quality settings while input goes on.
        preview: PreviewPolicy,
    },
    /// The shared curves, changed by another viewer: the page shows them
    /// (its frame follows from the server unasked).
    #[serde(rename = "curves_changed")]
    CurvesChanged {
        /// The four curves.
        curves: CurvesJson,
        /// What happened.
        message: String,
    },
    /// Curves for the page to use (after `L`).
    Curves {
        /// The four curves.
        curves: CurvesJson,
        /// Where they came from.
        message: String,
    },
    /// The curves were saved (after `P`).
    Saved {
        /// The files written.
        files: Vec<String>,
    },
    /// Something the page asked for failed.
    Error {
        /// What went wrong.
        message: String,
    },
}

/// How a preview frame is reduced from the full-quality settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PreviewPolicy {
    /// The shorter side of a preview image, pixels.
    pub max_side: usize,
    /// Slices are divided by this.
    pub slice_divisor: usize,
    /// The light buffer is divided by this.
    pub shadow_divisor: usize,
    /// Milliseconds without input after a preview after which the
    /// full-quality frame is rendered anyway (the page itself asks for it
    /// when input ends: this covers a page that never says so).
    pub idle_ms: u64,
    /// While the last full-quality frame took at most this many
    /// milliseconds, input is answered at full quality too (a renderer
    /// that keeps up needs no preview); `None`: always previews.
    pub full_when_under_ms: Option<f64>,
    /// A frame estimated to take longer than this (milliseconds, from the
    /// last frame's cost, see [`crate::budget`]) is rendered with fewer
    /// slices and a smaller light buffer, and says so in its header.
    pub max_frame_ms: f64,
}

impl Default for PreviewPolicy {
    fn default() -> Self {
        PreviewPolicy {
            max_side: 256,
            slice_divisor: 4,
            shadow_divisor: 4,
            idle_ms: 600,
            full_when_under_ms: None,
            max_frame_ms: 5000.0,
        }
    }
}

impl PreviewPolicy {
    /// `(width, height, slices, shadow_res)` of a preview frame of a
    /// `width × height` view with these full-quality settings: the image
    /// scaled (aspect kept) so its shorter side is `max_side` (never fewer
    /// than `max_side²` pixels), a quarter of the slices (at least 8) and a
    /// quarter of the light buffer (at least 64); never more than full
    /// quality.
    pub fn reduce(
        &self,
        width: usize,
        height: usize,
        slices: usize,
        shadow_res: usize,
    ) -> (usize, usize, usize, usize) {
        let short = width.min(height).max(1);
        let s = (self.max_side as f64 / short as f64).min(1.0);
        let w = ((width as f64 * s).round() as usize).max(1);
        let h = ((height as f64 * s).round() as usize).max(1);
        let sl = slices
            .div_ceil(self.slice_divisor.max(1))
            .max(8)
            .min(slices);
        let sr = (shadow_res / self.shadow_divisor.max(1))
            .max(64)
            .min(shadow_res);
        (w, h, sl, sr)
    }
}

/// The header of a binary frame message: a little-endian `u32` length,
/// this header as JSON, then the encoded image.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameHeader {
    /// The server's frame counter.
    pub frame: u64,
    /// The page's number of the input this frame shows.
    pub input: u64,
    /// `preview` or `full`.
    pub quality: String,
    /// `jpeg` or `png`.
    pub format: String,
    /// Image size.
    pub width: usize,
    /// Image size.
    pub height: usize,
    /// Slices rendered.
    pub slices: usize,
    /// Light-buffer resolution rendered.
    pub shadow_res: usize,
    /// The camera of this frame.
    pub azimuth: f64,
    /// The camera of this frame.
    pub elevation: f64,
    /// The camera of this frame.
    pub distance: f64,
    /// Passes 1 and 2 (light and render), milliseconds, slowest rank.
    pub render_ms: f64,
    /// Pass 3 (compositing), milliseconds, slowest rank.
    pub composite_ms: f64,
    /// Encoding the image, milliseconds.
    pub encode_ms: f64,
    /// Ranks rendering.
    pub ranks: usize,
    /// Why this frame has fewer slices or a smaller light buffer than
    /// asked (the work bound), or empty.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// A binary frame message.
pub fn frame_message(header: &FrameHeader, image: &[u8]) -> Vec<u8> {
    let json = serde_json::to_vec(header).expect("JSON of plain values");
    let mut out = Vec::with_capacity(4 + json.len() + image.len());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(image);
    out
}

/// Splits a binary frame message into its header and image bytes.
pub fn split_frame_message(msg: &[u8]) -> Option<(FrameHeader, &[u8])> {
    let n = u32::from_le_bytes(msg.get(..4)?.try_into().ok()?) as usize;
    let json = msg.get(4..4 + n)?;
    let header = serde_json::from_slice(json).ok()?;
    Some((header, &msg[4 + n..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view_json() -> String {
        r#"{"azimuth":10,"elevation":95,"distance":2.5,"slices":300,"shadow_res":512,
            "light":[-0.4,0.6,1],"ambient":0,"diffuse":1,"scattering":0,"background":[0,0,0]}"#
            .to_string()
    }

    fn curves() -> &'static str {
        "[[[0,0],[1,1]],[[0,0.5]],[[0,0],[0.5,1],[1,0]],[[0,0],[1,0.3]]]"
    }

    #[test]
    fn a_view_message_parses_and_clamps() {
        let text = format!(
            r#"{{"type":"view","seq":7,"preview":true,"view":{},"curves":{}}}"#,
            view_json(),
            curves()
        );
        let Command::Render {
            seq,
            preview,
            view,
            curves,
        } = parse_command(&text).unwrap()
        else {
            panic!("not a render");
        };
        assert_eq!((seq, preview), (7, true));
        assert_eq!(view.elevation, MAX_ELEVATION);
        assert_eq!(curves.unwrap().curves[2].points().len(), 3);
        // Without curves: the shared ones stay.
        let text = format!(
            r#"{{"type":"view","seq":8,"preview":false,"view":{}}}"#,
            view_json()
        );
        assert!(matches!(
            parse_command(&text),
            Ok(Command::Render { curves: None, .. })
        ));
    }

    #[test]
    fn save_and_load_parse() {
        let text = format!(r#"{{"type":"save","curves":{}}}"#, curves());
        assert!(matches!(parse_command(&text), Ok(Command::Save(_))));
        assert_eq!(parse_command(r#"{"type":"load"}"#), Ok(Command::Load));
    }

    #[test]
    fn malformed_messages_are_rejected_with_a_reason() {
        let bad = [
            "",
            "not json",
            "{}",
            r#"{"type":"explode"}"#,
            r#"{"type":"load","path":"/etc/passwd"}"#,
            r#"{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]]]}"#,
            r#"{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]],[[0.5,0],[0.5,1]]]}"#,
            r#"{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]],[[0.5,2]]]}"#,
            r#"{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]],[]]}"#,
            r#"{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]],[[0,0]]],"path":"x"}"#,
        ];
        for b in bad {
            assert!(parse_command(b).is_err(), "accepted {b:?}");
        }
        let zero_light = format!(
            r#"{{"type":"view","seq":1,"preview":false,"view":{},"curves":{}}}"#,
            view_json().replace("[-0.4,0.6,1]", "[0,0,0]"),
            curves()
        );
        assert!(parse_command(&zero_light).unwrap_err().contains("zero"));
        let many: Vec<String> = (0..=MAX_POINTS)
            .map(|i| format!("[{},0]", i as f64 / 1000.0))
            .collect();
        let text = format!(
            r#"{{"type":"save","curves":[[[0,0]],[[0,0]],[[0,0]],[{}]]}}"#,
            many.join(",")
        );
        assert!(parse_command(&text).unwrap_err().contains("more than"));
        let huge = format!(
            r#"{{"type":"load","x":"{}"}}"#,
            "a".repeat(MAX_MESSAGE_BYTES)
        );
        assert!(parse_command(&huge).unwrap_err().contains("bytes"));
    }

    #[test]
    fn preview_is_a_quarter_of_the_slices_at_256() {
        let p = PreviewPolicy::default();
        assert_eq!(p.reduce(512, 512, 300, 512), (256, 256, 75, 128));
        assert_eq!(p.reduce(1024, 512, 10, 64), (512, 256, 8, 64));
        assert_eq!(p.reduce(100, 50, 4, 32), (100, 50, 4, 32));
    }

    #[test]
    fn frame_messages_round_trip() {
        let h = FrameHeader {
            frame: 3,
            input: 9,
            quality: "full".into(),
            format: "png".into(),
            width: 2,
            height: 1,
            slices: 4,
            shadow_res: 64,
            azimuth: 1.0,
            elevation: 2.0,
            distance: 3.0,
            render_ms: 1.5,
            composite_ms: 0.5,
            encode_ms: 0.25,
            ranks: 1,
            note: String::new(),
        };
        let m = frame_message(&h, b"IMG");
        let (back, img) = split_frame_message(&m).unwrap();
        assert_eq!(back, h);
        assert_eq!(img, b"IMG");
        assert!(split_frame_message(&m[..3]).is_none());
    }
}
