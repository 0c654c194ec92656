//! Camera images: YUYV 4:2:2 (the NAO's format) and RGB8 converted to it.
//!
//! Everything downstream reads YUYV: an RGB image is converted once, to YCbCr
//! (ITU-R BT.601, full range, as JPEG uses) with the chroma of each pixel pair
//! averaged, which is exactly what the NAO camera delivers.

use thiserror::Error;

/// Largest accepted image side, pixels (a corrupt header must not allocate gigabytes).
pub const MAX_SIDE: u32 = 8192;

/// Why an image buffer was refused.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum ImageError {
    #[error("image size {width}x{height} is empty")]
    Empty { width: u32, height: u32 },
    #[error("image width {width} is odd; YUYV packs two pixels per 4 bytes")]
    OddWidth { width: u32 },
    #[error("image size {width}x{height} exceeds the limit of {MAX_SIDE} pixels per side")]
    TooLarge { width: u32, height: u32 },
    #[error("buffer holds {actual} bytes, a {width}x{height} {format} image needs {expected}")]
    WrongLength {
        width: u32,
        height: u32,
        format: &'static str,
        expected: usize,
        actual: usize,
    },
}

fn check_size(width: u32, height: u32) -> Result<(), ImageError> {
    if width == 0 || height == 0 {
        return Err(ImageError::Empty { width, height });
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(ImageError::TooLarge { width, height });
    }
    Ok(())
}

/// A borrowed YUYV 4:2:2 image: `Y0 U Y1 V` for each pair of pixels, rows packed.
#[derive(Clone, Copy, Debug)]
pub struct YuyvImage<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> YuyvImage<'a> {
    /// Wraps a buffer; refuses a wrong length, an odd width or an empty image.
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self, ImageError> {
        check_size(width, height)?;
        if width % 2 != 0 {
            return Err(ImageError::OddWidth { width });
        }
        let expected = width as usize * height as usize * 2;
        if data.len() != expected {
            return Err(ImageError::WrongLength {
                width,
                height,
                format: "YUYV",
                expected,
                actual: data.len(),
            });
        }
        Ok(Self { width, height, data })
    }
    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
    /// The bytes of row `v`.
    pub fn row(&self, v: u32) -> &'a [u8] {
        let stride = self.width as usize * 2;
        let start = v as usize * stride;
        &self.data[start..start + stride]
    }
    /// `(Y, Cb, Cr)` of the pixel at `(u, v)`.
    pub fn pixel(&self, u: u32, v: u32) -> [u8; 3] {
        let row = self.row(v);
        let pair = (u as usize / 2) * 4;
        let y = if u % 2 == 0 { row[pair] } else { row[pair + 2] };
        [y, row[pair + 1], row[pair + 3]]
    }
}

/// An owned YUYV image.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct YuyvBuffer {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl YuyvBuffer {
    /// A buffer filled with one colour `(Y, Cb, Cr)`.
    pub fn filled(width: u32, height: u32, ycbcr: [u8; 3]) -> Result<Self, ImageError> {
        check_size(width, height)?;
        if width % 2 != 0 {
            return Err(ImageError::OddWidth { width });
        }
        let quad = [ycbcr[0], ycbcr[1], ycbcr[0], ycbcr[2]];
        let data = quad
            .iter()
            .copied()
            .cycle()
            .take(width as usize * height as usize * 2)
            .collect();
        Ok(Self { width, height, data })
    }

    /// Converts packed RGB8 (3 bytes a pixel) to YUYV.
    pub fn from_rgb(width: u32, height: u32, rgb: &[u8]) -> Result<Self, ImageError> {
        check_size(width, height)?;
        if width % 2 != 0 {
            return Err(ImageError::OddWidth { width });
        }
        let expected = width as usize * height as usize * 3;
        if rgb.len() != expected {
            return Err(ImageError::WrongLength {
                width,
                height,
                format: "RGB8",
                expected,
                actual: rgb.len(),
            });
        }
        let mut data = Vec::with_capacity(width as usize * height as usize * 2);
        for pair in rgb.chunks_exact(6) {
            let a = rgb_to_ycbcr([pair[0], pair[1], pair[2]]);
            let b = rgb_to_ycbcr([pair[3], pair[4], pair[5]]);
            data.extend_from_slice(&[
                clamp_u8(a[0]),
                clamp_u8((a[1] + b[1]) / 2.0),
                clamp_u8(b[0]),
                clamp_u8((a[2] + b[2]) / 2.0),
            ]);
        }
        Ok(Self { width, height, data })
    }

    /// A borrowed view.
    pub fn view(&self) -> YuyvImage<'_> {
        YuyvImage {
            width: self.width,
            height: self.height,
            data: &self.data,
        }
    }

    /// Sets the pixel at `(u, v)`; the pair's chroma takes this pixel's colour.
    pub fn set_pixel(&mut self, u: u32, v: u32, ycbcr: [u8; 3]) {
        let i = (v as usize * self.width as usize + (u as usize & !1)) * 2;
        self.data[i + if u % 2 == 0 { 0 } else { 2 }] = ycbcr[0];
        self.data[i + 1] = ycbcr[1];
        self.data[i + 3] = ycbcr[2];
    }

    /// Converts back to RGB8 (for pictures).
    pub fn to_rgb(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.width as usize * self.height as usize * 3);
        for q in self.data.chunks_exact(4) {
            out.extend_from_slice(&ycbcr_to_rgb([q[0], q[1], q[3]]));
            out.extend_from_slice(&ycbcr_to_rgb([q[2], q[1], q[3]]));
        }
        out
    }
}

fn clamp_u8(v: f32) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

/// BT.601 full-range RGB to YCbCr (unrounded).
pub fn rgb_to_ycbcr(rgb: [u8; 3]) -> [f32; 3] {
    let [r, g, b] = rgb.map(f32::from);
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168_736 * r - 0.331_264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418_688 * g - 0.081_312 * b,
    ]
}

/// BT.601 full-range RGB to YCbCr, rounded to bytes.
pub fn rgb_to_ycbcr_u8(rgb: [u8; 3]) -> [u8; 3] {
    rgb_to_ycbcr(rgb).map(clamp_u8)
}

/// BT.601 full-range YCbCr to RGB.
pub fn ycbcr_to_rgb(ycbcr: [u8; 3]) -> [u8; 3] {
    let y = f32::from(ycbcr[0]);
    let cb = f32::from(ycbcr[1]) - 128.0;
    let cr = f32::from(ycbcr[2]) - 128.0;
    [
        clamp_u8(y + 1.402 * cr),
        clamp_u8(y - 0.344_136 * cb - 0.714_136 * cr),
        clamp_u8(y + 1.772 * cb),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_yuyv_buffer_of_the_wrong_length_is_an_error_not_a_panic() {
        let data = vec![0u8; 640 * 480 * 2 - 1];
        let err = YuyvImage::new(640, 480, &data).unwrap_err();
        assert!(matches!(
            err,
            ImageError::WrongLength {
                expected: 614_400,
                actual: 614_399,
                ..
            }
        ));
        assert!(matches!(
            YuyvImage::new(3, 2, &[0; 12]),
            Err(ImageError::OddWidth { .. })
        ));
        assert!(matches!(YuyvImage::new(0, 2, &[]), Err(ImageError::Empty { .. })));
        assert!(matches!(
            YuyvImage::new(1 << 20, 2, &[]),
            Err(ImageError::TooLarge { .. })
        ));
    }

    #[test]
    fn an_rgb_buffer_of_the_wrong_length_is_an_error() {
        assert!(matches!(
            YuyvBuffer::from_rgb(4, 2, &[0; 23]),
            Err(ImageError::WrongLength { expected: 24, .. })
        ));
    }

    #[test]
    fn pure_colours_convert_to_the_bt601_full_range_values() {
        assert_eq!(rgb_to_ycbcr_u8([255, 255, 255]), [255, 128, 128]);
        assert_eq!(rgb_to_ycbcr_u8([0, 0, 0]), [0, 128, 128]);
        assert_eq!(rgb_to_ycbcr_u8([255, 0, 0]), [76, 85, 255]);
        assert_eq!(rgb_to_ycbcr_u8([0, 0, 255]), [29, 255, 107]);
    }

    #[test]
    fn rgb_converted_to_yuyv_reads_back_per_pixel() {
        let rgb = [255, 0, 0, 255, 0, 0, 0, 0, 255, 0, 0, 255];
        let img = YuyvBuffer::from_rgb(2, 2, &rgb).unwrap();
        assert_eq!(img.view().pixel(0, 0), [76, 85, 255]);
        assert_eq!(img.view().pixel(1, 1), [29, 255, 107]);
        let back = img.to_rgb();
        assert!(back[0] > 250 && back[1] < 5 && back[2] < 5);
    }
}
