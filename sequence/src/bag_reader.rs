//! ROS 2 bag input: reads a rosbag2 MCAP file (a bag folder with `metadata.yaml` and its
//! `.mcap`, or the `.mcap` itself) into the frames, depth frames and IMU samples of a
//! [`crate::Sequence`], so the SLAM runs on a recording given as a bag.
//!
//! Decoded messages: `sensor_msgs/Image` (`mono16` / `16UC1` thermal counts; `32FC1` metres or
//! `16UC1` millimetres of depth, REP 118, 0 and non-finite = invalid) and `sensor_msgs/Imu`.
//! Timestamps are the message headers' stamps (the sensor clock), not the recording times. A
//! bag carries neither the radiometric constants nor shutter-correction flags, so the
//! calibration comes from a Kalibr `calibration.yaml` and every frame counts as live.
//!
//! The file is read into memory and the images are decoded eagerly (about 2 bytes per thermal
//! pixel and 4 per depth pixel: 160 KiB + 320 KiB per 320×256 frame pair).

use crate::cdr::CdrReader;
use crate::layout::{CAM0_TOPIC, DEPTH0_TOPIC, IMU0_TOPIC};
use crate::{Error, GrayImageF32, GrayImageU16, ImuSample, Result};
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Which topics hold what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopics {
    /// Thermal counts (`sensor_msgs/Image`, `mono16` or `16UC1`).
    pub thermal: String,
    /// Registered depth (`sensor_msgs/Image`, `32FC1` metres or `16UC1` millimetres); optional.
    pub depth: String,
    /// IMU (`sensor_msgs/Imu`); optional.
    pub imu: String,
}

impl Default for BagTopics {
    /// The topics isotherm's own bags use.
    fn default() -> Self {
        Self { thermal: CAM0_TOPIC.into(), depth: DEPTH0_TOPIC.into(), imu: IMU0_TOPIC.into() }
    }
}

/// A stamped image.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedImage<T> {
    /// Header stamp, ns.
    pub timestamp_ns: i64,
    /// The image.
    pub image: T,
}

/// What a bag holds, in stamp order per topic.
#[derive(Debug, Clone, Default)]
pub struct BagRecording {
    /// The MCAP file read.
    pub path: PathBuf,
    /// Thermal frames (raw counts).
    pub thermal: Vec<StampedImage<GrayImageU16>>,
    /// Depth frames (metres, NaN invalid).
    pub depth: Vec<StampedImage<GrayImageF32>>,
    /// IMU samples.
    pub imu: Vec<ImuSample>,
}

/// The `.mcap` file of a bag folder (the one `metadata.yaml` sits with), or `path` itself.
pub fn mcap_file(path: &Path) -> Result<PathBuf> {
    if path.is_file() {
        return Ok(path.to_path_buf());
    }
    let entries = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mut found: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "mcap")).collect();
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(Error::Bag { path: path.to_path_buf(), message: "no .mcap file in the bag folder".into() }),
        n => Err(Error::Bag { path: path.to_path_buf(), message: format!("{n} .mcap files: split bags are not supported, give one file") }),
    }
}

/// Whether `path` looks like a bag: an `.mcap` file, or a folder with `metadata.yaml` and no
/// `cam0/frames.csv`.
pub fn is_bag(path: &Path) -> bool {
    if path.is_file() {
        return path.extension().is_some_and(|x| x == "mcap");
    }
    path.join("metadata.yaml").is_file() && !path.join(crate::layout::CAM0_FRAMES).exists()
}

/// Reads the thermal, depth and IMU topics of a bag.
pub fn read_bag(path: &Path, topics: &BagTopics) -> Result<BagRecording> {
    let file = mcap_file(path)?;
    let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
    let bad = |message: String| Error::Bag { path: file.clone(), message };
    let mut recording = BagRecording { path: file.clone(), ..Default::default() };
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| bad(format!("not a readable MCAP file: {e}")))?;
    for (n, message) in stream.enumerate() {
        let message = message.map_err(|e| bad(format!("message {n}: {e}")))?;
        let topic = message.channel.topic.as_str();
        let context = |e: String| bad(format!("message {n} on {topic}: {e}"));
        if topic == topics.thermal {
            let (timestamp_ns, image) = decode_image(&message.data).map_err(context)?;
            recording.thermal.push(StampedImage { timestamp_ns, image: image.counts().map_err(context)? });
        } else if topic == topics.depth {
            let (timestamp_ns, image) = decode_image(&message.data).map_err(context)?;
            recording.depth.push(StampedImage { timestamp_ns, image: image.metres().map_err(context)? });
        } else if topic == topics.imu {
            recording.imu.push(decode_imu(&message.data).map_err(context)?);
        }
    }
    if recording.thermal.is_empty() {
        return Err(bad(format!("no messages on the thermal topic {}", topics.thermal)));
    }
    recording.thermal.sort_by_key(|f| f.timestamp_ns);
    recording.depth.sort_by_key(|f| f.timestamp_ns);
    recording.imu.sort_by_key(|s| s.timestamp_ns);
    Ok(recording)
}

/// A decoded `sensor_msgs/Image` before its samples are interpreted.
struct RawImage<'a> {
    width: usize,
    height: usize,
    encoding: String,
    big_endian: bool,
    step: usize,
    data: &'a [u8],
}

fn header_stamp_ns(r: &mut CdrReader) -> std::result::Result<i64, String> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    r.string()?;
    Ok(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
}

fn decode_image(bytes: &[u8]) -> std::result::Result<(i64, RawImage<'_>), String> {
    let mut r = CdrReader::new(bytes)?;
    let stamp = header_stamp_ns(&mut r)?;
    let (height, width) = (r.u32()? as usize, r.u32()? as usize);
    let encoding = r.string()?;
    let big_endian = r.u8()? != 0;
    let step = r.u32()? as usize;
    let data = r.bytes()?;
    Ok((stamp, RawImage { width, height, encoding, big_endian, step, data }))
}

impl RawImage<'_> {
    /// The `bytes_per_sample`-wide samples, row by row (rows may be padded to `step`).
    fn samples<const N: usize>(&self) -> std::result::Result<Vec<[u8; N]>, String> {
        let row = self.width * N;
        if self.height > 0 && (self.step < row || self.data.len() < self.step * (self.height - 1) + row) {
            return Err(format!(
                "{}×{} {} image with step {} needs more than its {} bytes",
                self.width,
                self.height,
                self.encoding,
                self.step,
                self.data.len()
            ));
        }
        let mut out = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            let line = &self.data[y * self.step..][..row];
            out.extend(line.chunks_exact(N).map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                if self.big_endian {
                    a.reverse();
                }
                a
            }));
        }
        Ok(out)
    }

    fn counts(&self) -> std::result::Result<GrayImageU16, String> {
        match self.encoding.as_str() {
            "mono16" | "16UC1" => {
                let data = self.samples::<2>()?.into_iter().map(u16::from_le_bytes).collect();
                Ok(GrayImageU16 { width: self.width, height: self.height, data })
            }
            other => Err(format!("thermal encoding {other:?} (expected mono16 or 16UC1)")),
        }
    }

    fn metres(&self) -> std::result::Result<GrayImageF32, String> {
        let data: Vec<f32> = match self.encoding.as_str() {
            "32FC1" => self
                .samples::<4>()?
                .into_iter()
                .map(f32::from_le_bytes)
                .map(|d| if d.is_finite() && d > 0.0 { d } else { f32::NAN })
                .collect(),
            "16UC1" => self
                .samples::<2>()?
                .into_iter()
                .map(u16::from_le_bytes)
                .map(|mm| if mm == 0 { f32::NAN } else { f32::from(mm) / 1000.0 })
                .collect(),
            other => return Err(format!("depth encoding {other:?} (expected 32FC1 or 16UC1)")),
        };
        Ok(GrayImageF32 { width: self.width, height: self.height, data })
    }
}

fn decode_imu(bytes: &[u8]) -> std::result::Result<ImuSample, String> {
    let mut r = CdrReader::new(bytes)?;
    let timestamp_ns = header_stamp_ns(&mut r)?;
    let mut vector = |skipped: usize| -> std::result::Result<Vector3<f64>, String> {
        (0..skipped).try_for_each(|_| r.f64().map(|_| ()))?;
        Ok(Vector3::new(r.f64()?, r.f64()?, r.f64()?))
    };
    // Orientation (4) and its covariance (9) come first, then each vector after the previous
    // one's covariance (9).
    let gyro = vector(4 + 9)?;
    let accel = vector(9)?;
    Ok(ImuSample { timestamp_ns, gyro_rad_s: gyro, accel_m_s2: accel })
}
