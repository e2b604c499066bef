//! Image operators (premultiplied over, transmittance multiply), framelets, and compositing over a small Comm trait.
