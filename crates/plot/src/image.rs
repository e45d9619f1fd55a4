//! RGB pixel buffers and PNG files (encoded and decoded with the `png` crate; plotters'
//! own encoder would pull in the `image` crate with JPEG support, twice the compile time).

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;

use crate::error::PlotError;

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Figure {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes.
    pub rgb: Vec<u8>,
}

impl Figure {
    /// Number of pixels exactly equal to `colour`.
    pub fn count_colour(&self, colour: [u8; 3]) -> usize {
        self.rgb.chunks_exact(3).filter(|p| *p == colour).count()
    }

    /// Fraction of pixels that differ from `background`.
    pub fn fraction_not(&self, background: [u8; 3]) -> f64 {
        let total = self.rgb.len() / 3;
        if total == 0 {
            return 0.0;
        }
        let differ = self
            .rgb
            .chunks_exact(3)
            .filter(|p| *p != background)
            .count();
        differ as f64 / total as f64
    }

    /// Writes the image as a PNG file.
    pub fn write_png(&self, path: &Path) -> Result<(), PlotError> {
        let file = File::create(path).map_err(|error| PlotError::Write {
            path: path.to_path_buf(),
            error,
        })?;
        let png_err = |e: png::EncodingError| match e {
            png::EncodingError::IoError(error) => PlotError::Write {
                path: path.to_path_buf(),
                error,
            },
            other => PlotError::Png {
                path: path.to_path_buf(),
                message: other.to_string(),
            },
        };
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Balanced);
        let mut writer = encoder.write_header().map_err(png_err)?;
        writer.write_image_data(&self.rgb).map_err(png_err)?;
        writer.finish().map_err(png_err)
    }
}

/// Reads a PNG file into 8-bit RGB (grey and alpha are converted; for tests and checks of
/// produced figures).
pub fn read_png(path: &Path) -> Result<Figure, PlotError> {
    let file = File::open(path).map_err(|error| PlotError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let bad = |message: String| PlotError::Png {
        path: path.to_path_buf(),
        message,
    };
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| bad(e.to_string()))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| bad("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| bad(e.to_string()))?;
    buf.truncate(info.buffer_size());
    let rgb = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| p.iter().take(3).copied())
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| {
                let g = p.first().copied().unwrap_or(0);
                [g, g, g]
            })
            .collect(),
        png::ColorType::Indexed => return Err(bad("indexed colour left after expansion".into())),
    };
    Ok(Figure {
        width: info.width,
        height: info.height,
        rgb,
    })
}

/// Width and height from a PNG file's signature and IHDR chunk, without decoding it.
pub fn png_size(path: &Path) -> Result<(u32, u32), PlotError> {
    let bytes = std::fs::read(path).map_err(|error| PlotError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    let bad = |message: &str| PlotError::Png {
        path: path.to_path_buf(),
        message: message.into(),
    };
    if bytes.get(..8) != Some(&SIGNATURE[..]) {
        return Err(bad("no PNG signature"));
    }
    if bytes.get(12..16) != Some(&b"IHDR"[..]) {
        return Err(bad("the first chunk is not IHDR"));
    }
    let be = |at: usize| -> Option<u32> {
        let b: [u8; 4] = bytes.get(at..at + 4)?.try_into().ok()?;
        Some(u32::from_be_bytes(b))
    };
    match (be(16), be(20)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(bad("IHDR is cut short")),
    }
}
