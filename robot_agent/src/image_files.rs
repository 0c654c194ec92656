//! Reading images from files (for tools and tests; the algorithm itself does no I/O).

use std::path::Path;

use thiserror::Error;

use crate::yuyv::{ImageError, YuyvBuffer};

/// Why an image file could not be read.
#[derive(Debug, Error)]
pub enum ImageFileError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot decode: {message}")]
    Decode { path: String, message: String },
    #[error("{path}: {source}")]
    Image {
        path: String,
        #[source]
        source: ImageError,
    },
}

/// Largest image file read, bytes.
pub const MAX_IMAGE_FILE_BYTES: u64 = 64 << 20;

/// Reads a JPEG or PNG file and converts it to YUYV.
pub fn load_image_file(path: &Path) -> Result<YuyvBuffer, ImageFileError> {
    let name = path.display().to_string();
    let io = |source| ImageFileError::Io {
        path: name.clone(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.len() > MAX_IMAGE_FILE_BYTES {
        return Err(ImageFileError::Decode {
            path: name,
            message: format!("{} bytes exceed the limit of {MAX_IMAGE_FILE_BYTES}", meta.len()),
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    decode_image(&bytes, &name)
}

/// Decodes JPEG or PNG bytes to YUYV; an odd width loses its last column.
pub fn decode_image(bytes: &[u8], name: &str) -> Result<YuyvBuffer, ImageFileError> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
    reader = reader.with_guessed_format().map_err(|e| ImageFileError::Decode {
        path: name.to_string(),
        message: e.to_string(),
    })?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(crate::yuyv::MAX_SIDE);
    limits.max_image_height = Some(crate::yuyv::MAX_SIDE);
    limits.max_alloc = Some(512 << 20);
    reader.limits(limits);
    let decoded = reader.decode().map_err(|e| ImageFileError::Decode {
        path: name.to_string(),
        message: e.to_string(),
    })?;
    let rgb = decoded.to_rgb8();
    let (w, h) = rgb.dimensions();
    let even = w & !1;
    let raw = if even == w {
        rgb.into_raw()
    } else {
        let mut out = Vec::with_capacity(even as usize * h as usize * 3);
        for row in rgb.as_raw().chunks_exact(w as usize * 3) {
            out.extend_from_slice(&row[..even as usize * 3]);
        }
        out
    };
    YuyvBuffer::from_rgb(even, h, &raw).map_err(|source| ImageFileError::Image {
        path: name.to_string(),
        source,
    })
}

/// Reads a raw YUYV file of the given size.
pub fn load_yuyv_file(path: &Path, width: u32, height: u32) -> Result<YuyvBuffer, ImageFileError> {
    let name = path.display().to_string();
    let data = std::fs::read(path).map_err(|source| ImageFileError::Io {
        path: name.clone(),
        source,
    })?;
    crate::yuyv::YuyvImage::new(width, height, &data).map_err(|source| ImageFileError::Image {
        path: name.clone(),
        source,
    })?;
    Ok(YuyvBuffer { width, height, data })
}

/// Writes RGB8 pixels as a PNG file.
pub fn save_png(path: &Path, width: u32, height: u32, rgb: Vec<u8>) -> Result<(), ImageFileError> {
    let name = path.display().to_string();
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or_else(|| ImageFileError::Decode {
        path: name.clone(),
        message: "pixel buffer does not match the size".into(),
    })?;
    img.save(path).map_err(|e| ImageFileError::Decode {
        path: name,
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_bytes_are_a_decode_error_naming_the_source() {
        let err = decode_image(b"\xff\xd8\xff garbage", "junk.jpg")
            .unwrap_err()
            .to_string();
        assert!(err.contains("junk.jpg"), "{err}");
    }

    #[test]
    fn a_png_round_trips_through_the_decoder() {
        let rgb: Vec<u8> = (0..4 * 2 * 3).map(|i| (i * 10) as u8).collect();
        let img = image::RgbImage::from_raw(4, 2, rgb).unwrap();
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .unwrap();
        let y = decode_image(&bytes, "mem.png").unwrap();
        assert_eq!((y.width, y.height), (4, 2));
    }
}
