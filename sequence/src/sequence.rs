//! Reading a sequence directory back: the tables eagerly, images on demand.

use crate::layout::*;
use crate::records::{read_body_csv, read_depth_frames_csv, read_frames_csv, read_imu_csv, read_tum};
use crate::{
    BodyState, Calibration, DepthFrameRecord, Error, FrameRecord, GrayImageF32, GrayImageU16, ImuSample, Manifest, Result, StampedPose,
};
use std::path::{Path, PathBuf};

/// A sequence on disk. Ground-truth fields are empty for real recordings.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The directory.
    pub dir: PathBuf,
    /// The manifest (absent for recordings not written by isotherm).
    pub manifest: Option<Manifest>,
    /// Calibration.
    pub calibration: Calibration,
    /// Thermal frames.
    pub frames: Vec<FrameRecord>,
    /// Depth frames.
    pub depth_frames: Vec<DepthFrameRecord>,
    /// IMU samples.
    pub imu: Vec<ImuSample>,
    /// Ground-truth world_from_camera at frame timestamps.
    pub groundtruth_cam0: Vec<StampedPose>,
    /// Ground-truth body states.
    pub groundtruth_body: Vec<BodyState>,
}

fn optional<T>(path: &Path, read: impl Fn(&Path) -> Result<Vec<T>>) -> Result<Vec<T>> {
    if path.exists() {
        read(path)
    } else {
        Ok(Vec::new())
    }
}

impl Sequence {
    /// Opens a sequence directory.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(Error::io(dir, std::io::Error::new(std::io::ErrorKind::NotFound, "sequence directory not found")));
        }
        let manifest_path = dir.join(MANIFEST);
        let manifest = if manifest_path.exists() { Some(Manifest::read(&manifest_path)?) } else { None };
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            calibration: Calibration::read(&dir.join(CALIBRATION))?,
            frames: read_frames_csv(&dir.join(CAM0_FRAMES))?,
            depth_frames: optional(&dir.join(DEPTH0_FRAMES), read_depth_frames_csv)?,
            imu: optional(&dir.join(IMU0_DATA), read_imu_csv)?,
            groundtruth_cam0: optional(&dir.join(GT_CAM0_TUM), read_tum)?,
            groundtruth_body: optional(&dir.join(GT_BODY), read_body_csv)?,
        })
    }

    /// Raw counts of a thermal frame.
    pub fn raw_frame(&self, frame: &FrameRecord) -> Result<GrayImageU16> {
        crate::image_io::read_png16(&self.dir.join(CAM0_RAW_DIR).join(&frame.filename))
    }

    /// Noisy depth in metres (NaN = invalid) of a depth frame.
    pub fn depth_frame_m(&self, frame: &DepthFrameRecord) -> Result<GrayImageF32> {
        let raw = crate::image_io::read_png16(&self.dir.join(DEPTH0_DIR).join(&frame.filename))?;
        let units = self.calibration.depth0.as_ref().map_or(DEPTH_UNITS_PER_M, |d| d.units_per_m);
        Ok(GrayImageF32 {
            width: raw.width,
            height: raw.height,
            data: raw.data.iter().map(|&v| if v == 0 { f32::NAN } else { (f64::from(v) / units) as f32 }).collect(),
        })
    }

    /// A ground-truth EXR image (`GT_RADIANCE_DIR`, `GT_SIGNAL_DIR`, `GT_FPN_DIR`, `GT_DEPTH_DIR`).
    pub fn groundtruth_image(&self, folder: &str, index: usize) -> Result<GrayImageF32> {
        crate::image_io::read_exr(&self.dir.join(folder).join(frame_file_name(index, "exr")))
    }
}
