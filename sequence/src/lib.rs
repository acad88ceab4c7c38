//! # isotherm-sequence
//!
//! The data model and on-disk layout of an isotherm sequence: calibration, thermal frames,
//! depth frames, IMU samples and ground truth. It depends on no other isotherm crate, so the
//! SLAM crate can read real recordings laid out the same way without ever seeing the simulator.
//!
//! Layout of a sequence directory (see [`layout`]):
//! ```text
//! manifest.toml  calibration.yaml  cam0/frames.csv  cam0/raw/*.png  depth0/frames.csv
//! depth0/*.png   imu0/data.csv     groundtruth/...   rosbag/metadata.yaml + rosbag/*.mcap
//! ```
//! Conventions: time is `i64` nanoseconds, poses are `world_from_<frame>` in f64, images f32.

pub mod atomic;
pub mod bag;
pub mod bag_reader;
pub mod calibration;
pub mod cdr;
pub mod error;
pub mod image_io;
pub mod layout;
pub mod lens;
pub mod manifest;
pub mod records;
pub mod sequence;
pub mod toml_text;

pub use calibration::{Calibration, CameraCalibration, DepthCalibration, ImuCalibration, Radiometry, ThermalCalibration};
pub use error::{Error, Result};
pub use image_io::{GrayImageF32, GrayImageU16};
pub use manifest::Manifest;
pub use records::{seconds_to_ns, BodyState, DepthFrameRecord, FrameRecord, ImuSample, Pose, StampedPose};
pub use sequence::Sequence;
