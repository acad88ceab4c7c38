//! Single-channel images and their files: 16-bit and 8-bit grayscale PNG (raw counts, depth,
//! AGC) and 32-bit float OpenEXR (ground-truth radiance, signal, FPN, depth). Row-major, top row first.

use crate::{Error, Result};
use std::io::BufWriter;
use std::path::Path;

/// A row-major 16-bit grayscale image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImageU16 {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` samples, row-major.
    pub data: Vec<u16>,
}

/// A row-major f32 single-channel image.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImageF32 {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` samples, row-major.
    pub data: Vec<f32>,
}

impl GrayImageF32 {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }
}

fn image_error(path: &Path, message: impl ToString) -> Error {
    Error::Image { path: path.to_path_buf(), message: message.to_string() }
}

fn encode_png(path: &Path, width: usize, height: usize, depth: png::BitDepth, bytes: &[u8]) -> Result<()> {
    let tmp = crate::atomic::tmp_path(path);
    let file = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(depth);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header().map_err(|e| image_error(path, e))?;
    writer.write_image_data(bytes).map_err(|e| image_error(path, e))?;
    writer.finish().map_err(|e| image_error(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Writes a 16-bit grayscale PNG.
pub fn write_png16(path: &Path, image: &GrayImageU16) -> Result<()> {
    let bytes: Vec<u8> = image.data.iter().flat_map(|v| v.to_be_bytes()).collect();
    encode_png(path, image.width, image.height, png::BitDepth::Sixteen, &bytes)
}

/// Writes an 8-bit grayscale PNG.
pub fn write_png8(path: &Path, width: usize, height: usize, data: &[u8]) -> Result<()> {
    encode_png(path, width, height, png::BitDepth::Eight, data)
}

/// Reads a grayscale PNG (8 or 16 bit) into 16-bit samples.
pub fn read_png16(path: &Path) -> Result<GrayImageU16> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().map_err(|e| image_error(path, e))?;
    let mut buffer = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buffer).map_err(|e| image_error(path, e))?;
    if info.color_type != png::ColorType::Grayscale {
        return Err(image_error(path, format!("expected grayscale, found {:?}", info.color_type)));
    }
    let (width, height) = (info.width as usize, info.height as usize);
    let data = match info.bit_depth {
        png::BitDepth::Sixteen => buffer[..info.buffer_size()].chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])).collect(),
        png::BitDepth::Eight => buffer[..info.buffer_size()].iter().map(|&v| u16::from(v)).collect(),
        other => return Err(image_error(path, format!("unsupported bit depth {other:?}"))),
    };
    Ok(GrayImageU16 { width, height, data })
}

/// Writes a single-channel f32 OpenEXR file (channel `Y`, ZIP-compressed, lossless).
pub fn write_exr(path: &Path, image: &GrayImageF32) -> Result<()> {
    use exr::prelude::*;
    let channel = AnyChannel::new("Y", FlatSamples::F32(image.data.clone()));
    let layer = Layer::new(
        (image.width, image.height),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(vec![channel])),
    );
    let tmp = crate::atomic::tmp_path(path);
    Image::from_layer(layer).write().non_parallel().to_file(&tmp).map_err(|e| image_error(path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| crate::Error::io(path, e))
}

/// Reads the first f32 channel of an OpenEXR file.
pub fn read_exr(path: &Path) -> Result<GrayImageF32> {
    let image = exr::prelude::read_first_flat_layer_from_file(path).map_err(|e| image_error(path, e))?;
    let layer = image.layer_data;
    let channel = layer.channel_data.list.first().ok_or_else(|| image_error(path, "no channels"))?;
    let data = match &channel.sample_data {
        exr::prelude::FlatSamples::F32(v) => v.clone(),
        exr::prelude::FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
        exr::prelude::FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
    };
    Ok(GrayImageF32 { width: layer.size.x(), height: layer.size.y(), data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png16_and_exr_round_trip_exactly() {
        let dir = std::env::temp_dir().join(format!("isotherm-img-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let image = GrayImageU16 { width: 5, height: 3, data: (0..15).map(|i| i * 1000 + 7).collect() };
        write_png16(&dir.join("a.png"), &image).unwrap();
        assert_eq!(read_png16(&dir.join("a.png")).unwrap(), image);
        let f = GrayImageF32 { width: 4, height: 2, data: vec![1.5, -2.0, 3.25e-3, 7.0, 0.0, 1e6, -1e-6, 42.0] };
        write_exr(&dir.join("a.exr"), &f).unwrap();
        assert_eq!(read_exr(&dir.join("a.exr")).unwrap(), f);
        std::fs::write(dir.join("bad.png"), b"not a png").unwrap();
        let err = read_png16(&dir.join("bad.png")).unwrap_err().to_string();
        assert!(err.contains("bad.png"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
