#!/usr/bin/env python3
"""Writes scenarios/thermal-inertial/*.toml (handheld walking, {slow, medium, fast} × {indoor,
outdoor}, 640×512, 30 s) and scenarios/thermal-inertial-stress/*.toml (short 320×256 variants
of the medium indoor walk with one driver fault each). Run from the repository root:
    python3 tools/make_thermal_inertial_scenarios.py

The walk: a closed loop (the polygon below, corners rounded by the simulator's C² waypoint
spline) at a constant medium walking speed, one waypoint every 1.5–2 s of base time; the
camera looks where a person carrying it would, alternating between a resting view (the way
ahead; indoors turned half-way towards the desk in the middle of the room) and the next point
of interest near it (a glance), as quaternion waypoints. `speed` rescales time, so slow covers half the path of
medium, fast twice as much, with twice the angular rates (the glances, and the gait of the
handheld perturbation). Peak |ω| of each file is checked by tests/scenarios_valid.rs.
"""
import math
import textwrap
from pathlib import Path

BASE_S = 62.0  # base time covered by the waypoints: fast (2×) over 30 s needs 60 s
LOOK_AHEAD_M = 3.0
MIN_TARGET_M = 2.5  # a glance target closer than this is skipped (no looking at one's feet)


WALKS = {
    "indoor": {
        "scene": 'file = "builtin:office"',
        "what": ["the built-in office (8 × 7 m: a desk with warm monitors and a seated person, a cold",
                 "window over a hot radiator, bookshelf, cabinet, server box, door)"],
        "speed_m_s": 0.7,
        "waypoint_s": 1.5,  # a glance every 3 s, at most 70° off the resting view
        "max_glance_deg": 70.0,
        "height_m": 1.45,
        "loop": [(2.3, -2.0), (2.5, 1.7), (-2.3, 2.1), (-2.7, -1.6)],
        "ahead_z": 1.2,
        "inward": 1.0,  # the resting view turns 45° from the way ahead towards the desk
        "poi": [(0.0, 0.2, 1.05), (3.5, 2.6, 0.6), (-1.2, 3.38, 0.7), (-1.2, 3.49, 1.55), (-3.75, -1.0, 1.2),
                (0.1, -0.75, 1.1), (1.8, -3.49, 1.0), (2.8, -3.2, 0.8), (4.0, 0.0, 1.4), (-4.0, 1.5, 1.4)],
    },
    "outdoor": {
        "scene": 'file = "builtin:courtyard"',
        "what": ["the built-in courtyard (sunlit and shaded facades with sky-mirroring windows, a tree,",
                 "hedge, bush, car, bench, lamp post and a pedestrian; sky 235–260 K)"],
        "speed_m_s": 1.3,
        "waypoint_s": 1.5,  # a glance every 3 s, at most 75° off the way ahead
        "max_glance_deg": 75.0,
        "height_m": 1.5,
        "loop": [(-6.0, -5.0), (-8.5, 1.0), (-8.3, 7.5), (-2.0, 7.8), (5.5, 7.2), (7.5, -0.5), (7.5, -5.5), (1.0, -6.5)],
        "ahead_z": 1.6,
        "inward": 0.0,
        "poi": [(-5.0, 9.74, 2.0), (-1.5, 9.74, 2.0), (2.0, 9.74, 2.0), (5.5, 9.74, 1.15), (3.0, 3.0, 1.5),
                (-4.0, 5.0, 0.8), (-7.0, 2.0, 0.6), (4.0, -3.0, 1.0), (-3.0, -2.0, 0.6), (0.0, 0.0, 2.0),
                (-1.0, 2.5, 1.2), (-10.0, 2.0, 3.0), (-10.0, -4.0, 2.0)],
    },
}

SPEEDS = {"slow": 0.5, "medium": 1.0, "fast": 2.0}
# Peak |ω| of the camera over the 30 s, rad/s, as tests/scenarios_valid.rs prints it.
PEAKS = {("indoor", "slow"): 0.81, ("indoor", "medium"): 1.79, ("indoor", "fast"): 3.59,
         ("outdoor", "slow"): 0.74, ("outdoor", "medium"): 2.27, ("outdoor", "fast"): 4.54}


def point_on_loop(loop, s):
    """Point and unit direction at arclength s along the closed polygon."""
    lengths = [math.dist(loop[i], loop[(i + 1) % len(loop)]) for i in range(len(loop))]
    s %= sum(lengths)
    for i, length in enumerate(lengths):
        if s <= length:
            (x0, y0), (x1, y1) = loop[i], loop[(i + 1) % len(loop)]
            u = s / length
            return (x0 + u * (x1 - x0), y0 + u * (y1 - y0)), ((x1 - x0) / length, (y1 - y0) / length)
        s -= length
    raise AssertionError("unreachable")


def waypoints(walk):
    points, next_poi = [], 0
    n = int(BASE_S / walk["waypoint_s"]) + 1
    for k in range(n):
        t = k * walk["waypoint_s"]
        (x, y), (dx, dy) = point_on_loop(walk["loop"], walk["speed_m_s"] * t)
        z = walk["height_m"]
        if walk["inward"] > 0.0:  # rest the view between the way ahead and the room's centre
            n = math.hypot(x, y)
            dx, dy = dx - walk["inward"] * x / n, dy - walk["inward"] * y / n
            n = math.hypot(dx, dy)
            dx, dy = dx / n, dy / n
        target = (x + LOOK_AHEAD_M * dx, y + LOOK_AHEAD_M * dy, walk["ahead_z"])
        if k % 2 == 1:  # a glance at the next point of interest far enough away, else ahead
            for step in range(len(walk["poi"])):
                poi = walk["poi"][(next_poi + step) % len(walk["poi"])]
                bearing = math.degrees(abs(math.remainder(math.atan2(poi[1] - y, poi[0] - x) - math.atan2(dy, dx), math.tau)))
                if math.dist(poi, (x, y, z)) >= MIN_TARGET_M and bearing <= walk["max_glance_deg"]:
                    target, next_poi = poi, (next_poi + step + 1) % len(walk["poi"])
                    break
        points.append((t, (x, y, z), target))
    return points


def look_at_quaternion(position, target, previous):
    """world_from_camera (optical frame: x right, y down, z forward; world z up) as x, y, z, w,
    on the same side as `previous` so that the simulator's component spline takes the short way."""
    f = [t - p for t, p in zip(target, position)]
    n = math.sqrt(sum(c * c for c in f))
    f = [c / n for c in f]
    r = [f[1], -f[0], 0.0]  # forward × up
    n = math.sqrt(r[0] ** 2 + r[1] ** 2)
    r = [c / n for c in r]
    d = [f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]]  # forward × right
    m = [[r[0], d[0], f[0]], [r[1], d[1], f[1]], [r[2], d[2], f[2]]]
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0:
        w = math.sqrt(1 + trace) / 2
        q = [(m[2][1] - m[1][2]) / (4 * w), (m[0][2] - m[2][0]) / (4 * w), (m[1][0] - m[0][1]) / (4 * w), w]
    else:
        i = max(range(3), key=lambda k: m[k][k])
        j, k = (i + 1) % 3, (i + 2) % 3
        v = math.sqrt(1 + m[i][i] - m[j][j] - m[k][k]) / 2
        q = [0.0, 0.0, 0.0, (m[k][j] - m[j][k]) / (4 * v)]
        q[i], q[j], q[k] = v, (m[j][i] + m[i][j]) / (4 * v), (m[k][i] + m[i][k]) / (4 * v)
    if previous is not None and sum(a * b for a, b in zip(q, previous)) < 0:
        q = [-c for c in q]
    return q


def fmt(v):
    return "[" + ", ".join(f"{c:.3f}" for c in v) + "]"


def trajectory(walk, speed):
    lines = ["[trajectory]", f'speed = "{speed}"', "", "[trajectory.waypoints]"]
    q = None
    for t, p, target in waypoints(walk):
        q = look_at_quaternion(p, target, q)
        lines += ["[[trajectory.waypoints.points]]", f"t_s = {t:.1f}", f"position_m = {fmt(p)}",
                  "quaternion_xyzw = [" + ", ".join(f"{c:.6f}" for c in q) + f"]  # looking at {fmt(target)}"]
    lines += ["", "# Gait: vertical/lateral bob and hand shake at walking frequencies (scaled by speed too).",
              "[trajectory.handheld]", "translation_rms_m = 0.012", "rotation_rms_deg = 1.2", "bandwidth_hz = 2.5", "components = 6"]
    return lines


def sensors(width, height, ground_truth_images):
    return f"""[camera]
rate_hz = 30.0
width = {width}
height = {height}
hfov_deg = 50.0

# FLIR ADK-class uncooled VOx core: τ 8 ms, rolling readout 27.8 µs per row.
[camera.microbolometer]
tau_s = 0.008
line_time_s = 27.8e-6

# Strong fixed-pattern noise (about twice the defaults) that drifts with the focal plane.
[camera.fpn]
column_counts_per_k = 60.0
shading_counts_per_k = 120.0
pixel_counts_per_k = 25.0
global_counts_per_k = 160.0
residual_counts = 4.0
gain_sigma = 0.02

# Shortly after power-on: warming by 6 K (τ 120 s, about 1.3 K over 30 s) plus a 0.05 K/√s walk.
[camera.sensor_temperature]
start_k = 300.0
warmup_k = 6.0
warmup_time_constant_s = 120.0
random_walk_k_per_sqrt_s = 0.05

# Flat-field correction off: the offsets drift uncorrected for the whole sequence.
[camera.nuc]
enabled = false

[camera.noise]
netd_k = 0.05

# Raw 14-bit counts, no AGC.
[camera.adc]
bits = 14
agc = "none"

[depth]
enabled = false

# 400 Hz BMI088-class MEMS IMU (datasheet: gyro 0.014 °/s/√Hz, accel 175 µg/√Hz), random walks
# and turn-on biases of a consumer part.
[imu]
rate_hz = 400.0
gyroscope_noise_density = 2.4e-4
gyroscope_random_walk = 2.0e-5
accelerometer_noise_density = 1.7e-3
accelerometer_random_walk = 4.0e-4
gyroscope_bias_rad_s = [0.004, -0.003, 0.002]
accelerometer_bias_m_s2 = [0.06, -0.05, 0.09]

[output]
ground_truth_images = {str(ground_truth_images).lower()}
"""


def comment(text):
    return ["# " + line for line in textwrap.wrap(text, width=98, break_on_hyphens=False, break_long_words=False)]


def main_file(place, speed):
    walk = WALKS[place]
    name = f"{place}-walk-{speed}"
    header = comment(
        f"Thermal-inertial, {place}, {speed} ({SPEEDS[speed]}× time): a handheld walk through {' '.join(walk['what'])} "
        f"at {walk['speed_m_s'] * SPEEDS[speed]:.2f} m/s along a closed loop, glancing between the way ahead and points of "
        f"interest, with gait bob and hand shake (peak |ω| {PEAKS[place, speed]} rad/s, checked by "
        "tests/scenarios_valid.rs). FLIR ADK-class 640×512 camera (τ 8 ms, 27.8 µs/row rolling readout, strong FPN "
        "drifting with the focal-plane temperature, no FFC, raw 14-bit counts, no AGC) and a BMI088-class IMU at 400 Hz; "
        "no depth. Ground-truth EXRs are off (three float images a frame: several GB at this size)."
    ) + ["# Generated by tools/make_thermal_inertial_scenarios.py; do not edit by hand.",
         "# Pass: ATE RMSE under SE(3) alignment <= 0.05 m and scale error (Sim(3)) <= 3 %."]
    body = [f'name = "thermal-inertial-{name}"', "seed = 21", "duration_s = 30.0", "", "[scene]", walk["scene"], ""]
    body += trajectory(walk, speed) + [""] + [sensors(640, 512, False)]
    body += ["[slam]", 'system = "trgs"', "time_limit_s = 14400.0", "", "[evaluation]", 'alignment = "se3"', "",
             "[criteria]", "ate_rmse_m = 0.05", "scale_error_pct = 3.0",
             "coverage_min = { success = 0.95, optional = true }"]
    return name, "\n".join(header + body) + "\n"


STRESS = {
    "dropped-frames": ("the camera driver drops 10 % of the frames (36 of 360, at random; the rest keep their stamps)",
                       12.0, ("[camera]", "drop_fraction = 0.1")),
    "imu-gap": ("the IMU stream has a 0.5 s gap at t = 6 s (200 samples missing; ground truth complete)",
                12.0, ("[imu]", "gaps = [[6.0, 0.5]]")),
    "nuc-every-10s": ("a flat-field correction every 10 s freezes the output for 0.5 s (frames flagged nuc; 15 s so "
                      "that 4.5 s follow the one at 10 s)", 15.0, None),
    "time-offset-5ms": ("the data carry a 5 ms camera–IMU offset that calibration.yaml does not report "
                        "(t_imu = t_cam + 0.005 s, calibration says 0)", 12.0, ("[imu]", "unmodelled_timeshift_s = 0.005")),
}


def stress_file(kind):
    what, duration, extra = STRESS[kind]
    walk = WALKS["indoor"]
    header = comment(
        f"Thermal-inertial stress, {kind}: the medium indoor walk (thermal-inertial/indoor-walk-medium.toml) where {what}. "
        f"Short and low-resolution so that it generates and runs at CI scale: {duration:.0f} s at 320×256 (the camera "
        "model otherwise the same: τ 8 ms, 27.8 µs/row, strong drifting FPN, raw counts; 400 Hz IMU)."
    ) + ["# Generated by tools/make_thermal_inertial_scenarios.py; do not edit by hand.",
         "# The criteria only ask for a verdict: a loose ATE, the scale error (optional), most frames tracked."]
    text = sensors(320, 256, True)
    if kind == "nuc-every-10s":
        text = text.replace("# Flat-field correction off: the offsets drift uncorrected for the whole sequence.\n[camera.nuc]\nenabled = false",
                            "# A flat-field correction every 10 s (none on drift), the shutter closed for 0.5 s.\n"
                            "[camera.nuc]\nenabled = true\ninterval_s = 10.0\ndrift_threshold_k = 0.0\nfreeze_s = 0.5")
    elif extra:
        table, line = extra
        text = text.replace(f"{table}\n", f"{table}\n{line}\n", 1)
    body = [f'name = "thermal-inertial-stress-{kind}"', "seed = 21", f"duration_s = {duration:.1f}", "", "[scene]", walk["scene"], ""]
    body += trajectory(walk, "medium") + [""] + [text]
    body += ["[slam]", 'system = "trgs"', "time_limit_s = 3600.0",
             "# 320×256 block-averaged by 2 to TRGS-SLAM's working 160×128 (its default 4 is for 640×512).",
             'set = ["input.downsample_factor=2"]', "", "[evaluation]", 'alignment = "se3"', "",
             "[criteria]", "ate_rmse_m = { success = 0.15, acceptable = 0.3 }",
             "scale_error_pct = { success = 5.0, acceptable = 10.0, optional = true }", "coverage_min = 0.8"]
    return kind, "\n".join(header + body) + "\n"


def main():
    root = Path(__file__).resolve().parents[1]
    out = root / "scenarios/thermal-inertial"
    out.mkdir(exist_ok=True)
    for place in WALKS:
        for speed in SPEEDS:
            name, text = main_file(place, speed)
            (out / f"{name}.toml").write_text(text)
    out = root / "scenarios/thermal-inertial-stress"
    out.mkdir(exist_ok=True)
    for kind in STRESS:
        name, text = stress_file(kind)
        (out / f"{name}.toml").write_text(text)


if __name__ == "__main__":
    main()
