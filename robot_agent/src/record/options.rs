//! What a recording keeps of the camera, and how its chunks are compressed
//! ([`RecordOptions`]), with the command-line flags that set them
//! ([`RecordArgs`], shared by `robot_agent run` and `sim_team game`).

use serde::{Deserialize, Serialize};

/// How a recording keeps the camera images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ImageFormat {
    /// The frames' YUYV pixels as received (`foxglove.RawImage`): the replay
    /// recomputes every result bit for bit. About 0.6 MB per 640x480 frame.
    Raw,
    /// JPEG (`foxglove.CompressedImage`) at `--record-jpeg-quality`: Foxglove
    /// shows the camera; a replay recomputes on lossy pixels.
    Jpeg,
    /// No images: Foxglove shows everything else; a replay feeds the team's and
    /// the GameController's messages again and reports the recorded results.
    None,
}

impl ImageFormat {
    /// Its name in the configuration record and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Raw => "raw",
            Self::Jpeg => "jpeg",
            Self::None => "none",
        }
    }
}

/// How a recording's chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ChunkCompression {
    /// Zstandard: the smallest files.
    Zstd,
    /// LZ4: less CPU, larger files.
    Lz4,
    /// None.
    None,
}

impl ChunkCompression {
    pub(crate) fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::None => None,
        }
    }
}

/// What a recording keeps of the camera and how it is compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordOptions {
    pub images: ImageFormat,
    /// JPEG quality, 1 to 100.
    pub jpeg_quality: u8,
    /// Keep the image of every n-th frame only (1: every frame); every frame's
    /// input, pose and result are kept whatever this says.
    pub image_every: u32,
    pub compression: ChunkCompression,
}

impl Default for RecordOptions {
    /// Every frame's raw image, zstd chunks: a replay recomputes every result.
    fn default() -> Self {
        Self {
            images: ImageFormat::Raw,
            jpeg_quality: DEFAULT_JPEG_QUALITY,
            image_every: 1,
            compression: ChunkCompression::Zstd,
        }
    }
}

/// JPEG quality unless told otherwise.
pub const DEFAULT_JPEG_QUALITY: u8 = 80;

impl RecordOptions {
    /// Whether frame number `index` (from 0) keeps its image.
    pub fn keeps_image(&self, index: u64) -> bool {
        self.images != ImageFormat::None && index % u64::from(self.image_every.max(1)) == 0
    }

    /// Whether a replay has the exact pixels of every frame.
    pub fn every_frame_raw(&self) -> bool {
        self.images == ImageFormat::Raw && self.image_every <= 1
    }
}

/// The recording's flags, as `robot_agent run` and `sim_team game` take them.
#[derive(Clone, Debug, clap::Args)]
pub struct RecordArgs {
    /// What the recording keeps of the camera: `raw` (every result replays bit
    /// for bit), `jpeg` (Foxglove shows the camera), `none` (confidences,
    /// commands, team and GameController messages only); docs/recording.md has
    /// the megabytes per robot and half of each
    #[arg(long, value_enum, default_value_t = ImageFormat::Raw)]
    pub record_images: ImageFormat,
    /// JPEG quality of `--record-images jpeg`, 1 to 100
    #[arg(long, default_value_t = DEFAULT_JPEG_QUALITY,
          value_parser = clap::value_parser!(u8).range(1..=100))]
    pub record_jpeg_quality: u8,
    /// Keep the image of every n-th frame only (every frame's input, pose and
    /// result are kept)
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=3600))]
    pub record_image_every: u32,
    /// Compression of the recording's chunks
    #[arg(long, value_enum, default_value_t = ChunkCompression::Zstd)]
    pub record_compression: ChunkCompression,
}

impl RecordArgs {
    /// The options these flags set.
    pub fn options(&self) -> RecordOptions {
        RecordOptions {
            images: self.record_images,
            jpeg_quality: self.record_jpeg_quality,
            image_every: self.record_image_every,
            compression: self.record_compression,
        }
    }
}
