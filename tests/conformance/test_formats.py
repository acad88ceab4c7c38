"""The ROS 2 bag decodes with the official mcap readers and equals the folder; EXR files open
with the OpenEXR package (acceptance 6). Also checks the EuRoC/TUM/Kalibr text layouts."""
from pathlib import Path

import numpy as np
from PIL import Image
from mcap_ros2.reader import read_ros2_messages

from conftest import generate, read_euroc_imu, read_exr

EUROC_HEADER = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"


def test_bag_matches_folder_and_exr_opens(tmp_path, repo_root):
    text = (repo_root / "scenarios/quickstart.toml").read_text().replace("width = 320", "width = 80").replace("height = 256", "height = 64")
    seq = generate(tmp_path, text, "--frames", "6")
    frames = [line.split(",") for line in (seq / "cam0/frames.csv").read_text().splitlines()[1:]]
    stamps, gyro, accel = read_euroc_imu(seq / "imu0/data.csv")
    assert (seq / "imu0/data.csv").read_text().splitlines()[0] == EUROC_HEADER
    images, depths, imu, topics = {}, {}, [], set()
    for m in read_ros2_messages(str(seq / "rosbag" / "quickstart_0.mcap")):
        msg = m.ros_msg
        topics.add(m.channel.topic)
        if m.channel.topic == "/cam0/image_raw":
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert msg.encoding == "mono16"
            images[stamp] = np.frombuffer(bytes(msg.data), dtype="<u2").reshape(msg.height, msg.width)
        elif m.channel.topic == "/depth0/image":
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            depths[stamp] = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(msg.height, msg.width)
        elif m.channel.topic == "/imu0":
            imu.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z, msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z))
    assert topics == {"/cam0/image_raw", "/cam0/camera_info", "/depth0/image", "/imu0", "/groundtruth/pose", "/tf_static"}
    assert len(images) == len(frames) == 6
    for f in frames:
        png = np.array(Image.open(seq / "cam0/raw" / f[5]))
        np.testing.assert_array_equal(images[int(f[1])], png)
        depth_png = np.array(Image.open(seq / "depth0" / f[5])).astype(np.float64) / 5000.0
        bag_depth = depths[int(f[1])]
        valid = depth_png > 0
        assert np.all(np.isnan(bag_depth[~valid]))
        np.testing.assert_allclose(bag_depth[valid], depth_png[valid], rtol=1e-6)
        exact = read_exr(seq / "groundtruth/depth0" / f[5].replace(".png", ".exr"))
        assert exact.dtype == np.float32 and exact.shape == png.shape
        assert np.median(np.abs(exact[valid] - depth_png[valid])) < 0.02
        for folder in ["radiance", "signal", "fpn"]:
            image = read_exr(seq / "groundtruth/cam0" / folder / f[5].replace(".png", ".exr"))
            assert image.shape == png.shape and np.all(np.isfinite(image))
    imu = np.array(imu)
    assert len(imu) == len(stamps)
    np.testing.assert_array_equal(imu[:, 0].astype(np.int64), stamps)
    np.testing.assert_allclose(imu[:, 1:4], gyro, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(imu[:, 4:7], accel, rtol=1e-9, atol=1e-15)
    tum = np.loadtxt(seq / "groundtruth/cam0.tum")
    assert tum.shape == (6, 8)
    np.testing.assert_allclose(np.linalg.norm(tum[:, 4:8], axis=1), 1.0, atol=1e-9)
