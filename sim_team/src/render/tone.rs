//! The image disturbances of a frame as lookup tables.

use super::*;

/// The image disturbances of one frame as lookup tables: gain on Y, and gain and
/// white balance on a pixel pair's summed Cb or Cr (fixed point, 8 fractional
/// bits); noise added to Y before rounding.
pub(super) struct Tone {
    /// `Y · gain + ½`, in 1/256 levels.
    pub(super) y: [i64; 256],
    /// The pair's chroma from the sum of its two pixels' Cb (or Cr).
    pub(super) cb: [u8; 511],
    pub(super) cr: [u8; 511],
    /// Half the width of the uniform noise, in 1/256 levels: √3 σ.
    pub(super) noise_q: i64,
}

impl Tone {
    pub(super) fn new(fx: &Effects) -> Self {
        let q8 = |v: f64| (v * 256.0).round() as i64;
        let gain_q = q8(fx.gain);
        let chroma_q = q8(fx.gain.sqrt());
        let chroma = |sum: i64, shift: i64| {
            (((sum - 256) * chroma_q / 2 + shift + (128 << 8) + 128) >> 8).clamp(0, 255) as u8
        };
        let (wb_cb, wb_cr) = (q8(fx.white_balance[0]), q8(fx.white_balance[1]));
        Self {
            y: std::array::from_fn(|c| c as i64 * gain_q + 128),
            cb: std::array::from_fn(|sum| chroma(sum as i64, wb_cb)),
            cr: std::array::from_fn(|sum| chroma(sum as i64, wb_cr)),
            noise_q: q8(fx.noise.max(0.0) * 3.0f64.sqrt()),
        }
    }

    /// One image row in YUYV from its pixels' colours.
    #[inline(always)]
    pub(super) fn write_row(&self, colours: &[[u8; 3]], noise: &[i64], row: &mut [u8]) {
        for ((pair, n), out) in colours
            .chunks_exact(2)
            .zip(noise.chunks_exact(2))
            .zip(row.chunks_exact_mut(4))
        {
            let (a, b) = (pair[0], pair[1]);
            let ya = self.y[usize::from(a[0])] + n[0];
            let yb = self.y[usize::from(b[0])] + n[1];
            out[0] = (ya >> 8).clamp(0, 255) as u8;
            out[1] = self.cb[usize::from(a[1]) + usize::from(b[1])];
            out[2] = (yb >> 8).clamp(0, 255) as u8;
            out[3] = self.cr[usize::from(a[2]) + usize::from(b[2])];
        }
    }
}
