//! Premultiplied RGBA images, framelets and the *over* operator.

/// One premultiplied RGBA pixel.
pub type Rgba = [f32; 4];

/// `front over back` for premultiplied colours: `C = C_f + (1 − A_f)·C_b`
/// (alpha alike).
#[inline]
pub fn over(front: Rgba, back: Rgba) -> Rgba {
    let t = 1.0 - front[3];
    [
        front[0] + t * back[0],
        front[1] + t * back[1],
        front[2] + t * back[2],
        front[3] + t * back[3],
    ]
}

/// A rectangle of pixels, `x`, `y` its top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width in pixels.
    pub w: usize,
    /// Height in pixels.
    pub h: usize,
}

impl Rect {
    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.w * self.h
    }
}

/// A rank's partial image: premultiplied RGBA over the screen rectangle its
/// region covers; pixels outside it are transparent.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Framelet {
    /// Where it lies in the frame.
    pub rect: Rect,
    /// `rect.w × rect.h` pixels, row 0 the top.
    pub pixels: Vec<Rgba>,
}

/// A full premultiplied RGBA frame, row 0 the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` pixels.
    pub pixels: Vec<Rgba>,
}

impl Image {
    /// A fully transparent image.
    pub fn transparent(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            pixels: vec![[0.0; 4]; width * height],
        }
    }

    /// Pixel `(x, y)`.
    pub fn get(&self, x: usize, y: usize) -> Rgba {
        self.pixels[y * self.width + x]
    }

    /// Puts `f` under what the image holds: `self = self over f`.
    pub fn over_framelet_below(&mut self, f: &Framelet) {
        for row in 0..f.rect.h {
            let dst = (f.rect.y + row) * self.width + f.rect.x;
            let src = row * f.rect.w;
            for i in 0..f.rect.w {
                self.pixels[dst + i] = over(self.pixels[dst + i], f.pixels[src + i]);
            }
        }
    }

    /// 8-bit RGB after putting the image over `background`:
    /// `round(255·clamp(C + (1 − A)·bg, 0, 1))`.
    pub fn to_rgb8(&self, background: [f64; 3]) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.pixels.len() * 3);
        for p in &self.pixels {
            let t = 1.0 - p[3] as f64;
            for c in 0..3 {
                let v = (p[c] as f64 + t * background[c]).clamp(0.0, 1.0);
                out.push((255.0 * v).round() as u8);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn over_is_associative_and_has_identity() {
        let a = [0.2, 0.1, 0.0, 0.4];
        let b = [0.1, 0.3, 0.2, 0.5];
        let c = [0.05, 0.05, 0.3, 0.6];
        let l = over(over(a, b), c);
        let r = over(a, over(b, c));
        for i in 0..4 {
            assert!((l[i] - r[i]).abs() < 1e-7);
        }
        assert_eq!(over([0.0; 4], b), b);
        assert_eq!(over(a, [0.0; 4]), a);
    }

    #[test]
    fn rgb8_puts_over_background() {
        let img = Image {
            width: 1,
            height: 1,
            pixels: vec![[0.5, 0.0, 0.0, 0.5]],
        };
        assert_eq!(img.to_rgb8([0.0, 1.0, 0.2]), vec![128, 128, 26]);
    }
}
