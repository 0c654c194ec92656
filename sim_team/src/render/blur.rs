//! Motion blur of a finished image.

use super::*;

/// Blurs every row horizontally with a box of `length` pixels (a camera panning
/// while its shutter is open): each pixel's Y becomes the mean over the box
/// `[x − k/2, x − k/2 + k)` clipped to the row, and, from four pixels on, Cb and Cr
/// over `k/2` pixel pairs likewise. Prefix sums: linear in the image size.
pub fn motion_blur(img: &mut YuyvBuffer, length: f64) {
    let k = (length.round() as usize).max(1);
    if k < 2 {
        return;
    }
    let w = img.width as usize;
    if k == 2 {
        // The common case (a head turning at 1 rad/s, 8 ms exposure at 320x240):
        // the mean of each pixel's Y and its left neighbour's.
        for line in img.data.chunks_exact_mut(w * 2) {
            let mut prev = line[0];
            for px in line.chunks_exact_mut(2) {
                let y = px[0];
                px[0] = ((u16::from(prev) + u16::from(y)) / 2) as u8;
                prev = y;
            }
        }
        return;
    }
    let inv: Vec<u32> = (0..=k)
        .map(|n| if n == 0 { 0 } else { (1 << 16) / n as u32 + 1 })
        .collect();
    let mut values = vec![0u32; w];
    let mut prefix = vec![0u32; w + 1];
    let mut box_mean = |values: &[u32], out: &mut [u32], k: usize| {
        let n = values.len();
        let mut acc = 0;
        prefix[0] = 0;
        for (p, v) in prefix[1..=n].iter_mut().zip(values) {
            acc += v;
            *p = acc;
        }
        let half = k / 2;
        for (x, o) in out.iter_mut().enumerate() {
            let (a, b) = (x.saturating_sub(half), (x + k - half).min(n));
            *o = ((prefix[b] - prefix[a]) * inv[b - a]) >> 16;
        }
    };
    let mut means = vec![0u32; w];
    let kp = k / 2;
    for line in img.data.chunks_exact_mut(w * 2) {
        for (v, px) in values.iter_mut().zip(line.chunks_exact(2)) {
            *v = u32::from(px[0]);
        }
        box_mean(&values, &mut means, k);
        for (px, m) in line.chunks_exact_mut(2).zip(&means) {
            px[0] = *m as u8;
        }
        if kp >= 2 {
            for off in [1, 3] {
                for (v, quad) in values.iter_mut().zip(line.chunks_exact(4)) {
                    *v = u32::from(quad[off]);
                }
                box_mean(&values[..w / 2], &mut means[..w / 2], kp);
                for (quad, m) in line.chunks_exact_mut(4).zip(&means[..w / 2]) {
                    quad[off] = *m as u8;
                }
            }
        }
    }
}
