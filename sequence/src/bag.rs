//! ROS 2 bag output: an MCAP file (profile `ros2`, CDR messages, `ros2msg` schemas) plus the
//! rosbag2 `metadata.yaml`, so `ros2 bag play`, Foxglove and the mcap readers open it.
//!
//! Topics: `/cam0/image_raw` (mono16 counts), `/cam0/camera_info`, `/depth0/image` (32FC1 metres,
//! NaN invalid, REP 118), `/imu0`, `/groundtruth/pose` (world_from_camera) and `/tf_static`.
//! Messages must be written in non-decreasing time order.

use crate::cdr::CdrWriter;
use crate::{CameraCalibration, Error, GrayImageU16, ImuSample, Pose, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

const SEPARATOR: &str = "================================================================================\n";
const HEADER_DEF: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const TIME_DEF: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const QUAT_DEF: &str = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const VEC3_DEF: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

fn definition(main: &str, deps: &[&str]) -> String {
    let mut text = main.to_owned();
    for dep in deps {
        text.push_str(SEPARATOR);
        text.push_str(dep);
    }
    text
}

/// The ROS message types the bag uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum MessageType {
    Image,
    CameraInfo,
    Imu,
    PoseStamped,
    TfMessage,
}

impl MessageType {
    fn name(self) -> &'static str {
        match self {
            MessageType::Image => "sensor_msgs/msg/Image",
            MessageType::CameraInfo => "sensor_msgs/msg/CameraInfo",
            MessageType::Imu => "sensor_msgs/msg/Imu",
            MessageType::PoseStamped => "geometry_msgs/msg/PoseStamped",
            MessageType::TfMessage => "tf2_msgs/msg/TFMessage",
        }
    }

    fn definition(self) -> String {
        match self {
            MessageType::Image => definition(
                "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
                &[HEADER_DEF, TIME_DEF],
            ),
            MessageType::CameraInfo => definition(
                "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
                &[HEADER_DEF, TIME_DEF, "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"],
            ),
            MessageType::Imu => definition(
                "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
                &[HEADER_DEF, TIME_DEF, QUAT_DEF, VEC3_DEF],
            ),
            MessageType::PoseStamped => definition(
                "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
                &[HEADER_DEF, TIME_DEF, "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n", "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n", QUAT_DEF],
            ),
            MessageType::TfMessage => definition(
                "geometry_msgs/TransformStamped[] transforms\n",
                &[
                    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
                    HEADER_DEF,
                    TIME_DEF,
                    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
                    VEC3_DEF,
                    QUAT_DEF,
                ],
            ),
        }
    }
}

/// A static transform `parent_from_child` for `/tf_static`.
#[derive(Debug, Clone)]
pub struct StaticTransform {
    /// Parent frame id.
    pub parent: String,
    /// Child frame id.
    pub child: String,
    /// The transform mapping child-frame points into the parent frame.
    pub parent_from_child: Pose,
}

struct TopicState {
    channel_id: u16,
    message_type: MessageType,
    count: u64,
    static_qos: bool,
}

/// Writes a ROS 2 bag folder.
pub struct BagWriter {
    dir: PathBuf,
    mcap_path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: BTreeMap<MessageType, u16>,
    topics: BTreeMap<String, TopicState>,
    first_ns: Option<i64>,
    last_ns: i64,
}

fn bag_error(path: &Path, e: impl ToString) -> Error {
    Error::Bag { path: path.to_path_buf(), message: e.to_string() }
}

fn stamp_u64(timestamp_ns: i64) -> u64 {
    timestamp_ns.max(0) as u64
}

impl BagWriter {
    /// Creates `dir/` with `<name>_0.mcap` inside.
    pub fn create(dir: &Path, name: &str) -> Result<Self> {
        crate::atomic::create_dir(dir)?;
        let mcap_path = dir.join(format!("{name}_0.mcap"));
        let file = File::create(&mcap_path).map_err(|e| Error::io(&mcap_path, e))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library("isotherm-sequence")
            .compression(None)
            // mcap 0.24 writes the summary's schema/channel copies in HashMap order, which makes
            // bags differ run to run; they are optional (the data section has them), so skip them.
            // Without them a chunk index would point readers at channels they cannot resolve, so
            // the file is unchunked: readers scan it linearly (valid MCAP, deterministic bytes).
            .use_chunks(false)
            .repeat_schemas(false)
            .repeat_channels(false)
            .create(BufWriter::new(file))
            .map_err(|e| bag_error(&mcap_path, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            mcap_path,
            writer,
            schemas: BTreeMap::new(),
            topics: BTreeMap::new(),
            first_ns: None,
            last_ns: 0,
        })
    }

    fn channel(&mut self, topic: &str, message_type: MessageType, static_qos: bool) -> Result<u16> {
        if let Some(state) = self.topics.get(topic) {
            return Ok(state.channel_id);
        }
        let schema_id = match self.schemas.get(&message_type) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(message_type.name(), "ros2msg", message_type.definition().as_bytes())
                    .map_err(|e| bag_error(&self.mcap_path, e))?;
                self.schemas.insert(message_type, id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        metadata.insert("offered_qos_profiles".to_owned(), qos_profile(static_qos));
        let channel_id = self.writer.add_channel(schema_id, topic, "cdr", &metadata).map_err(|e| bag_error(&self.mcap_path, e))?;
        self.topics.insert(topic.to_owned(), TopicState { channel_id, message_type, count: 0, static_qos });
        Ok(channel_id)
    }

    fn write(&mut self, topic: &str, message_type: MessageType, timestamp_ns: i64, data: &[u8], static_qos: bool) -> Result<()> {
        let channel_id = self.channel(topic, message_type, static_qos)?;
        let state = self.topics.get_mut(topic).ok_or_else(|| bag_error(&self.mcap_path, "unknown topic"))?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: state.count as u32,
            log_time: stamp_u64(timestamp_ns),
            publish_time: stamp_u64(timestamp_ns),
        };
        state.count += 1;
        self.first_ns = Some(self.first_ns.map_or(timestamp_ns, |f| f.min(timestamp_ns)));
        self.last_ns = self.last_ns.max(timestamp_ns);
        self.writer.write_to_known_channel(&header, data).map_err(|e| bag_error(&self.mcap_path, e))
    }

    /// Writes a `sensor_msgs/Image` with `mono16` samples (little-endian).
    pub fn write_mono16(&mut self, topic: &str, frame_id: &str, timestamp_ns: i64, image: &GrayImageU16) -> Result<()> {
        let data: Vec<u8> = image.data.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut w = CdrWriter::new();
        w.header(timestamp_ns, frame_id)
            .u32(image.height as u32)
            .u32(image.width as u32)
            .string("mono16")
            .u8(0)
            .u32(image.width as u32 * 2)
            .bytes(&data);
        self.write(topic, MessageType::Image, timestamp_ns, &w.finish(), false)
    }

    /// Writes a `sensor_msgs/Image` with `32FC1` samples (little-endian).
    pub fn write_float_image(
        &mut self,
        topic: &str,
        frame_id: &str,
        timestamp_ns: i64,
        width: usize,
        height: usize,
        values: &[f32],
    ) -> Result<()> {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut w = CdrWriter::new();
        w.header(timestamp_ns, frame_id).u32(height as u32).u32(width as u32).string("32FC1").u8(0).u32(width as u32 * 4).bytes(&data);
        self.write(topic, MessageType::Image, timestamp_ns, &w.finish(), false)
    }

    /// Writes a `sensor_msgs/CameraInfo` (plumb_bob = radtan).
    pub fn write_camera_info(&mut self, topic: &str, frame_id: &str, timestamp_ns: i64, camera: &CameraCalibration) -> Result<()> {
        let [fx, fy, cx, cy] = camera.intrinsics;
        let [k1, k2, p1, p2] = camera.distortion_coeffs;
        let mut w = CdrWriter::new();
        w.header(timestamp_ns, frame_id)
            .u32(camera.resolution[1] as u32)
            .u32(camera.resolution[0] as u32)
            .string("plumb_bob")
            .f64_sequence(&[k1, k2, p1, p2, 0.0])
            .f64_array(&[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0])
            .f64_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
            .f64_array(&[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
            .u32(0)
            .u32(0)
            .u32(0)
            .u32(0)
            .u32(0)
            .u32(0)
            .u8(0);
        self.write(topic, MessageType::CameraInfo, timestamp_ns, &w.finish(), false)
    }

    /// Writes a `sensor_msgs/Imu` (orientation unknown: `orientation_covariance[0] = -1`, per REP 145).
    pub fn write_imu(&mut self, topic: &str, frame_id: &str, sample: &ImuSample) -> Result<()> {
        let mut w = CdrWriter::new();
        let mut orientation_cov = [0.0; 9];
        orientation_cov[0] = -1.0;
        let (g, a) = (sample.gyro_rad_s, sample.accel_m_s2);
        w.header(sample.timestamp_ns, frame_id)
            .f64_array(&[0.0, 0.0, 0.0, 1.0])
            .f64_array(&orientation_cov)
            .f64_array(&[g.x, g.y, g.z])
            .f64_array(&[0.0; 9])
            .f64_array(&[a.x, a.y, a.z])
            .f64_array(&[0.0; 9]);
        self.write(topic, MessageType::Imu, sample.timestamp_ns, &w.finish(), false)
    }

    /// Writes a `geometry_msgs/PoseStamped`.
    pub fn write_pose(&mut self, topic: &str, frame_id: &str, timestamp_ns: i64, pose: &Pose) -> Result<()> {
        let t = pose.translation.vector;
        let q = pose.rotation.quaternion();
        let mut w = CdrWriter::new();
        w.header(timestamp_ns, frame_id).f64_array(&[t.x, t.y, t.z, q.i, q.j, q.k, q.w]);
        self.write(topic, MessageType::PoseStamped, timestamp_ns, &w.finish(), false)
    }

    /// Writes one `/tf_static` message holding all static transforms.
    pub fn write_tf_static(&mut self, timestamp_ns: i64, transforms: &[StaticTransform]) -> Result<()> {
        let mut w = CdrWriter::new();
        w.u32(transforms.len() as u32);
        for tf in transforms {
            let t = tf.parent_from_child.translation.vector;
            let q = tf.parent_from_child.rotation.quaternion();
            w.header(timestamp_ns, &tf.parent).string(&tf.child).f64_array(&[t.x, t.y, t.z, q.i, q.j, q.k, q.w]);
        }
        self.write("/tf_static", MessageType::TfMessage, timestamp_ns, &w.finish(), true)
    }

    /// Finishes the MCAP file and writes `metadata.yaml`.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| bag_error(&self.mcap_path, e))?;
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns - start;
        let total: u64 = self.topics.values().map(|t| t.count).sum();
        let file_name = self.mcap_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let mut yaml = format!(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  message_count: {total}\n  topics_with_message_count:\n"
        );
        for (name, state) in &self.topics {
            yaml.push_str(&format!(
                "    - topic_metadata:\n        name: {name}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"{}\"\n      message_count: {}\n",
                state.message_type.name(),
                qos_profile(state.static_qos).replace('\n', "\\n"),
                state.count
            ));
        }
        yaml.push_str(&format!(
            "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file_name}\n  files:\n    - path: {file_name}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {total}\n"
        ));
        crate::atomic::write_file(&self.dir.join("metadata.yaml"), yaml.as_bytes())
    }
}

fn qos_profile(static_qos: bool) -> String {
    let durability = if static_qos { 1 } else { 2 };
    format!(
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
    )
}
