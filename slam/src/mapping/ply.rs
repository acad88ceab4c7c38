//! 3DGS PLY maps: binary little-endian, one `vertex` element with the standard properties
//! `x y z nx ny nz f_dc_0 f_dc_1 f_dc_2 opacity scale_0 scale_1 scale_2 rot_0 rot_1 rot_2 rot_3`
//! (opacity as a logit, scales as logs, rot as w x y z — the layout 3DGS writes and splat
//! viewers read) plus `intensity`, our thermal value. Viewers show the intensity as grey:
//! f_dc_k = (intensity − 0.5)/C₀ with C₀ = 0.2820948 (the degree-0 SH constant). On import
//! the exact `intensity` property wins; without it (a file from another tool) the intensity
//! is C₀·mean(f_dc) + 0.5. Written with a tmp+rename; a hand-written codec because the job is
//! one fixed element (the Rust PLY crates are unmaintained), ~150 lines.

use crate::error::{Result, SlamError};
use crate::raster::gaussians::GaussianMap;
use crate::real::Real;
use std::io::Write as _;
use std::path::Path;

/// The degree-0 spherical-harmonic constant.
pub const SH_C0: f64 = 0.282_094_791_773_878_14;

const PROPERTIES: [&str; 18] = [
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "f_dc_0",
    "f_dc_1",
    "f_dc_2",
    "opacity",
    "scale_0",
    "scale_1",
    "scale_2",
    "rot_0",
    "rot_1",
    "rot_2",
    "rot_3",
    "intensity",
];

/// Encodes a map as PLY bytes.
pub fn encode<R: Real>(map: &GaussianMap<R>) -> Vec<u8> {
    let mut out = Vec::with_capacity(256 + map.len() * PROPERTIES.len() * 4);
    let _ = write!(out, "ply\nformat binary_little_endian 1.0\ncomment isotherm thermal Gaussian map\nelement vertex {}\n", map.len());
    for p in PROPERTIES {
        let _ = writeln!(out, "property float {p}");
    }
    out.extend_from_slice(b"end_header\n");
    for i in 0..map.len() {
        let g = map.get(i);
        let intensity = g.intensity.f64() as f32;
        let dc = ((g.intensity.f64() - 0.5) / SH_C0) as f32;
        let values = [
            g.mean[0].f64() as f32,
            g.mean[1].f64() as f32,
            g.mean[2].f64() as f32,
            0.0,
            0.0,
            0.0,
            dc,
            dc,
            dc,
            g.opacity_logit.f64() as f32,
            g.log_scale[0].f64() as f32,
            g.log_scale[1].f64() as f32,
            g.log_scale[2].f64() as f32,
            g.rotation[0].f64() as f32,
            g.rotation[1].f64() as f32,
            g.rotation[2].f64() as f32,
            g.rotation[3].f64() as f32,
            intensity,
        ];
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes a map (tmp + rename).
pub fn write<R: Real>(path: &Path, map: &GaussianMap<R>) -> Result<()> {
    isotherm_sequence::atomic::write_file(path, &encode(map)).map_err(|e| SlamError::Invalid(e.to_string()))
}

fn bad(path: &Path, message: impl Into<String>) -> SlamError {
    SlamError::Format { path: path.to_path_buf(), message: message.into() }
}

/// Decodes PLY bytes (binary little-endian float/double vertex properties; any order, extra properties ignored).
pub fn decode<R: Real>(path: &Path, bytes: &[u8]) -> Result<GaussianMap<R>> {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or_else(|| bad(path, "no end_header line"))?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| bad(path, "header is not text"))?;
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err(bad(path, "not a PLY file (first line must be 'ply')"));
    }
    let (mut count, mut props, mut in_vertex) = (None, Vec::<(String, usize)>::new(), false);
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["format", fmt, _] if *fmt != "binary_little_endian" => {
                return Err(bad(path, format!("line {}: format {fmt} not supported", n + 2)))
            }
            ["element", "vertex", c] => {
                count = Some(c.parse::<usize>().map_err(|_| bad(path, format!("line {}: bad vertex count", n + 2)))?);
                in_vertex = true;
            }
            ["element", ..] => in_vertex = false,
            ["property", ty, name] if in_vertex => {
                let size = match *ty {
                    "float" | "float32" => 4,
                    "double" | "float64" => 8,
                    other => return Err(bad(path, format!("line {}: property type {other} not supported", n + 2))),
                };
                props.push(((*name).to_owned(), size));
            }
            _ => {}
        }
    }
    let count = count.ok_or_else(|| bad(path, "no vertex element"))?;
    let find = |name: &str| -> Option<(usize, usize)> {
        let mut offset = 0;
        for (p, size) in &props {
            if p == name {
                return Some((offset, *size));
            }
            offset += size;
        }
        None
    };
    let stride: usize = props.iter().map(|p| p.1).sum();
    let body = &bytes[end + 11..];
    if body.len() < count * stride {
        return Err(bad(path, format!("truncated: {count} vertices need {} bytes, found {}", count * stride, body.len())));
    }
    let required = ["x", "y", "z", "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"];
    for r in required {
        if find(r).is_none() {
            return Err(bad(path, format!("missing property {r}")));
        }
    }
    let read = |row: &[u8], name: &str| -> Option<f64> {
        let (o, size) = find(name)?;
        Some(if size == 4 {
            f64::from(f32::from_le_bytes(row[o..o + 4].try_into().ok()?))
        } else {
            f64::from_le_bytes(row[o..o + 8].try_into().ok()?)
        })
    };
    let mut map = GaussianMap::new();
    for i in 0..count {
        let row = &body[i * stride..(i + 1) * stride];
        let v = |name: &str| R::of(read(row, name).unwrap_or(0.0));
        let intensity = match read(row, "intensity") {
            Some(t) => R::of(t),
            None => {
                let dc: Vec<f64> = ["f_dc_0", "f_dc_1", "f_dc_2"].iter().filter_map(|n| read(row, n)).collect();
                R::of(if dc.is_empty() { 0.5 } else { SH_C0 * dc.iter().sum::<f64>() / dc.len() as f64 + 0.5 })
            }
        };
        map.push(crate::raster::gaussians::Gaussian {
            mean: [v("x"), v("y"), v("z")],
            log_scale: [v("scale_0"), v("scale_1"), v("scale_2")],
            rotation: [v("rot_0"), v("rot_1"), v("rot_2"), v("rot_3")],
            opacity_logit: v("opacity"),
            intensity,
        });
    }
    Ok(map)
}

/// Reads a map.
pub fn read<R: Real>(path: &Path) -> Result<GaussianMap<R>> {
    let bytes = std::fs::read(path).map_err(|e| SlamError::Io { path: path.to_path_buf(), source: e })?;
    decode(path, &bytes)
}
