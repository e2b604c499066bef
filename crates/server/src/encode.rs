//! Frame encoding: JPEG for previews (small and fast), PNG for
//! full-quality frames (lossless, so the picture the page shows and saves
//! is exactly the renderer's 8-bit output).

/// An image format for frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Baseline JPEG.
    Jpeg,
    /// 8-bit RGB PNG.
    Png,
}

impl Format {
    /// `jpeg` or `png`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Jpeg => "jpeg",
            Format::Png => "png",
        }
    }
}

/// JPEG quality of preview frames.
pub const JPEG_QUALITY: u8 = 85;

/// Encodes `rgb` (8-bit RGB, row 0 the top, `width × height`).
pub fn encode(rgb: &[u8], width: usize, height: usize, format: Format) -> Result<Vec<u8>, String> {
    if rgb.len() != width * height * 3 {
        return Err(format!(
            "{} bytes for a {width} x {height} RGB image",
            rgb.len()
        ));
    }
    match format {
        Format::Jpeg => {
            let (w, h) = (
                u16::try_from(width).map_err(|_| "JPEG width over 65535".to_string())?,
                u16::try_from(height).map_err(|_| "JPEG height over 65535".to_string())?,
            );
            let mut out = Vec::with_capacity(width * height / 4);
            jpeg_encoder::Encoder::new(&mut out, JPEG_QUALITY)
                .encode(rgb, w, h, jpeg_encoder::ColorType::Rgb)
                .map_err(|e| e.to_string())?;
            Ok(out)
        }
        Format::Png => {
            let mut out = Vec::with_capacity(width * height);
            {
                let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                enc.set_compression(png::Compression::Fast);
                let mut w = enc.write_header().map_err(|e| e.to_string())?;
                w.write_image_data(rgb).map_err(|e| e.to_string())?;
            }
            Ok(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| [(i % w * 255 / w) as u8, (i / w * 255 / h) as u8, 128])
            .collect()
    }

    #[test]
    fn png_round_trips_exactly() {
        let rgb = gradient(37, 11);
        let bytes = encode(&rgb, 37, 11, Format::Png).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (37, 11));
        assert_eq!(&buf[..info.buffer_size()], &rgb[..]);
    }

    #[test]
    fn jpeg_has_markers_and_size() {
        let bytes = encode(&gradient(64, 48), 64, 48, Format::Jpeg).unwrap();
        assert_eq!(&bytes[..2], &[0xFF, 0xD8]);
        assert_eq!(&bytes[bytes.len() - 2..], &[0xFF, 0xD9]);
        // SOF0 holds height then width.
        let sof = bytes.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
        let h = u16::from_be_bytes([bytes[sof + 5], bytes[sof + 6]]);
        let w = u16::from_be_bytes([bytes[sof + 7], bytes[sof + 8]]);
        assert_eq!((w, h), (64, 48));
    }

    #[test]
    fn a_wrong_length_is_an_error() {
        assert!(encode(&[0; 5], 2, 1, Format::Png).is_err());
    }
}
