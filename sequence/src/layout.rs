//! File names of the sequence layout, in one place.

/// Version of the on-disk format written by this crate.
pub const FORMAT_VERSION: u32 = 1;
/// Manifest, written last.
pub const MANIFEST: &str = "manifest.toml";
/// Kalibr-style calibration.
pub const CALIBRATION: &str = "calibration.yaml";
/// Thermal frame table.
pub const CAM0_FRAMES: &str = "cam0/frames.csv";
/// Raw 14-bit counts as 16-bit PNG.
pub const CAM0_RAW_DIR: &str = "cam0/raw";
/// Optional 8-bit AGC images.
pub const CAM0_AGC_DIR: &str = "cam0/agc";
/// Depth frame table.
pub const DEPTH0_FRAMES: &str = "depth0/frames.csv";
/// Depth PNG folder (16-bit, [`DEPTH_UNITS_PER_M`] per metre).
pub const DEPTH0_DIR: &str = "depth0";
/// IMU samples (EuRoC layout).
pub const IMU0_DATA: &str = "imu0/data.csv";
/// Ground-truth body (IMU) states at the IMU rate (EuRoC state_groundtruth_estimate0).
pub const GT_BODY: &str = "groundtruth/body.csv";
/// Ground-truth world_from_camera at frame timestamps (TUM).
pub const GT_CAM0_TUM: &str = "groundtruth/cam0.tum";
/// Noise- and bias-free IMU.
pub const GT_IMU0_CLEAN: &str = "groundtruth/imu0_clean.csv";
/// Ground truth of moving scene objects: `NAME.tum`, world_from_object at every camera timestamp.
pub const GT_OBJECTS_DIR: &str = "groundtruth/objects";
/// Sharp radiance EXR folder.
pub const GT_RADIANCE_DIR: &str = "groundtruth/cam0/radiance";
/// Blurred microbolometer signal EXR folder.
pub const GT_SIGNAL_DIR: &str = "groundtruth/cam0/signal";
/// FPN offset EXR folder (counts).
pub const GT_FPN_DIR: &str = "groundtruth/cam0/fpn";
/// Exact depth EXR folder (metres).
pub const GT_DEPTH_DIR: &str = "groundtruth/depth0";
/// ROS 2 bag folder.
pub const ROSBAG_DIR: &str = "rosbag";
/// Bag topic of the thermal counts (`sensor_msgs/Image`, mono16).
pub const CAM0_TOPIC: &str = "/cam0/image_raw";
/// Bag topic of the registered depth (`sensor_msgs/Image`, 32FC1 metres).
pub const DEPTH0_TOPIC: &str = "/depth0/image";
/// Bag topic of the IMU (`sensor_msgs/Imu`).
pub const IMU0_TOPIC: &str = "/imu0";
/// Depth PNG scale (TUM convention).
pub const DEPTH_UNITS_PER_M: f64 = 5000.0;
/// EuRoC IMU header line, exactly.
pub const EUROC_IMU_HEADER: &str =
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";
/// EuRoC ground-truth header line.
pub const EUROC_GT_HEADER: &str = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]";
/// Header of cam0/frames.csv.
pub const FRAMES_HEADER: &str = "index,timestamp_ns,first_row_ns,line_time_ns,nuc,filename";
/// Header of depth0/frames.csv.
pub const DEPTH_FRAMES_HEADER: &str = "index,timestamp_ns,filename";

/// File name of frame `index` with extension `ext`.
pub fn frame_file_name(index: usize, ext: &str) -> String {
    format!("{index:06}.{ext}")
}
