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

    /// The part of the rectangle within rows `[y0, y1)`.
    pub fn rows(&self, y0: usize, y1: usize) -> Rect {
        let (a, b) = (self.y.max(y0), (self.y + self.h).min(y1));
        if a >= b || self.w == 0 {
            Rect {
                x: self.x,
                y: a.min(y1),
                w: 0,
                h: 0,
            }
        } else {
            Rect {
                x: self.x,
                y: a,
                w: self.w,
                h: b - a,
            }
        }
    }

    /// The smallest rectangle holding both (an empty one adds nothing).
    pub fn union(&self, o: &Rect) -> Rect {
        if o.area() == 0 {
            return *self;
        }
        if self.area() == 0 {
            return *o;
        }
        let (x0, y0) = (self.x.min(o.x), self.y.min(o.y));
        let (x1, y1) = (
            (self.x + self.w).max(o.x + o.w),
            (self.y + self.h).max(o.y + o.h),
        );
        Rect {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
        }
    }
}

impl Framelet {
    /// The framelet as it travels: its rectangle as four little-endian
    /// `u64` (`x, y, w, h`), then its pixels' `f32`s in native order.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(32 + 16 * self.pixels.len());
        for c in [self.rect.x, self.rect.y, self.rect.w, self.rect.h] {
            v.extend_from_slice(&(c as u64).to_le_bytes());
        }
        v.extend_from_slice(crate::to_bytes(&self.pixels));
        v
    }

    /// The inverse of [`Framelet::to_bytes`]; `None` if the bytes are not
    /// a framelet (too short, or pixels that do not fill the rectangle).
    pub fn from_bytes(b: &[u8]) -> Option<Framelet> {
        let head = b.get(..32)?;
        let [x, y, w, h] = std::array::from_fn(|i| {
            let c: [u8; 8] = head[8 * i..8 * i + 8].try_into().expect("8 bytes");
            u64::from_le_bytes(c) as usize
        });
        let pixels: Vec<Rgba> = crate::from_bytes(&b[32..])?;
        (pixels.len() == w.checked_mul(h)?).then_some(Framelet {
            rect: Rect { x, y, w, h },
            pixels,
        })
    }

    /// The part of the framelet within rows `[y0, y1)`.
    pub fn rows(&self, y0: usize, y1: usize) -> Framelet {
        let r = self.rect.rows(y0, y1);
        let mut pixels = Vec::with_capacity(r.area());
        for y in r.y..r.y + r.h {
            let start = (y - self.rect.y) * self.rect.w;
            pixels.extend_from_slice(&self.pixels[start..start + self.rect.w]);
        }
        Framelet { rect: r, pixels }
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

    /// The pixels of `r` as a framelet.
    pub fn framelet(&self, r: Rect) -> Framelet {
        let mut pixels = Vec::with_capacity(r.area());
        for y in r.y..r.y + r.h {
            let start = y * self.width + r.x;
            pixels.extend_from_slice(&self.pixels[start..start + r.w]);
        }
        Framelet { rect: r, pixels }
    }

    /// Puts `f` over what the image holds: `self = f over self`.
    pub fn over_framelet_above(&mut self, f: &Framelet) {
        for (dst, src) in self.rows_under(f) {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = over(*s, *d);
            }
        }
    }

    /// Puts `f` under what the image holds: `self = self over f`.
    pub fn over_framelet_below(&mut self, f: &Framelet) {
        for (dst, src) in self.rows_under(f) {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = over(*d, *s);
            }
        }
    }

    /// Each row of `f` with the image's pixels under it, as slices (one
    /// bounds check a row instead of two a pixel, so the loops vectorise).
    fn rows_under<'s, 'f>(
        &'s mut self,
        f: &'f Framelet,
    ) -> impl Iterator<Item = (&'s mut [Rgba], &'f [Rgba])> {
        let Rect { x, y, w, h } = f.rect;
        let width = self.width;
        self.pixels
            .chunks_exact_mut(width.max(1))
            .skip(y)
            .take(if w == 0 { 0 } else { h })
            .map(move |row| &mut row[x..x + w])
            .zip(f.pixels.chunks_exact(w.max(1)))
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
