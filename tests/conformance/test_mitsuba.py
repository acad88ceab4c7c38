"""A static view rendered by isotherm and by Mitsuba 3 (scalar_rgb, equal channels, same
geometry, area emitters of radiance ε·L(T), diffuse reflectance 1 − ε, constant environment
L(T_env), path tracing to depth 2 = emission + one bounce) agrees within 1 % mean relative
error per pixel (acceptance 2). isotherm uses hemisphere reflection with one bounce and a
0 K reflected ambient, which is exactly Mitsuba's max_depth = 2 estimator."""
import numpy as np
import mitsuba as mi

from conftest import band_radiance, generate, read_exr

mi.set_variant("scalar_rgb")

T_ENV = 260.0
OBJECTS = [
    # name, shape, params, position, rotation (roll, pitch, yaw deg), emissivity, temperature
    ("floor", "box", [8.0, 8.0, 0.2], [0.0, 0.0, -0.1], [0.0, 0.0, 0.0], 0.9, 292.0),
    ("wall", "box", [0.2, 8.0, 4.0], [4.0, 0.0, 2.0], [0.0, 0.0, 0.0], 0.85, 297.0),
    ("block", "box", [0.8, 0.6, 0.9], [2.2, 0.7, 0.45], [0.0, 0.0, 25.0], 0.8, 310.0),
    ("ball", "sphere", 0.45, [2.0, -0.9, 0.6], [0.0, 0.0, 0.0], 0.7, 330.0),
]
WIDTH, HEIGHT, HFOV = 96, 72, 60.0


def scene_toml():
    lines = [f"[environment]\nsky_zenith_k = {T_ENV}\nsky_horizon_k = {T_ENV}\nground_k = {T_ENV}\nreflected_temperature_k = 0.0\n"]
    for name, shape, params, pos, rot, eps, t in OBJECTS:
        size = f"size_m = {params}" if shape == "box" else f"radius_m = {params}"
        lines.append(f'[[object]]\nname = "{name}"\nshape = "{shape}"\n{size}\nposition_m = {pos}\nrotation_deg = {rot}\nmaterial = {{ emissivity = {eps}, temperature = {{ value_k = {t} }} }}\n')
    return "\n".join(lines)


SCENARIO = f"""
name = "mitsuba"
seed = 5
duration_s = 0.034
[scene]
file = "scene.toml"
[trajectory.xyz_shake]
center_m = [0.0, 0.0, 1.2]
look_at_m = [3.0, 0.0, 0.6]
amplitude_m = [0.0, 0.0, 0.0]
frequency_hz = [1.0, 1.0, 1.0]
[camera]
width = {WIDTH}
height = {HEIGHT}
hfov_deg = {HFOV}
distortion = [0.0, 0.0, 0.0, 0.0]
[camera.microbolometer]
line_time_s = 0.0
[camera.render]
reflection = "hemisphere"
hemisphere_samples = 64
max_bounces = 1
subpixel_grid = 4
[depth]
enabled = false
[imu]
enabled = false
[output]
rosbag = false
"""


def mitsuba_scene(radiance):
    T = mi.ScalarTransform4f
    scene = {"type": "scene", "integrator": {"type": "path", "max_depth": 2}, "env": {"type": "constant", "radiance": {"type": "rgb", "value": [radiance[T_ENV]] * 3}}}
    origin, target = np.array([0.0, 0.0, 1.2]), np.array([3.0, 0.0, 0.6])
    forward = (target - origin) / np.linalg.norm(target - origin)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    scene["sensor"] = {
        "type": "perspective",
        "fov": HFOV,
        "fov_axis": "x",
        "to_world": T().look_at(origin=origin.tolist(), target=target.tolist(), up=(-down).tolist()),
        "film": {"type": "hdrfilm", "width": WIDTH, "height": HEIGHT, "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": 512},
    }
    for name, shape, params, pos, rot, eps, t in OBJECTS:
        transform = T().translate(pos).rotate([0, 0, 1], rot[2]).rotate([0, 1, 0], rot[1]).rotate([1, 0, 0], rot[0])
        if shape == "box":
            transform = transform.scale([p / 2 for p in params])
            shape_dict = {"type": "cube", "to_world": transform}
        else:
            shape_dict = {"type": "sphere", "to_world": transform.scale(params)}
        shape_dict["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0 - eps] * 3}}
        shape_dict["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [eps * radiance[t]] * 3}}
        scene[name] = shape_dict
    return mi.load_dict(scene)


def test_static_view_matches_mitsuba_within_1_percent(tmp_path):
    seq = generate(tmp_path, SCENARIO, files={"scene.toml": scene_toml()})
    ours = read_exr(seq / "groundtruth/cam0/radiance/000000.exr").astype(np.float64)
    temperatures = sorted({T_ENV, *[o[6] for o in OBJECTS]})
    values, _ = band_radiance(temperatures)
    radiance = dict(zip(temperatures, values))
    image = np.array(mi.render(mitsuba_scene(radiance), spp=512))[:, :, 0].astype(np.float64)
    assert image.shape == ours.shape
    relative = np.abs(ours - image) / image
    print(f"mean relative error {relative.mean():.5f}, flipped {np.abs(ours[:, ::-1] - image).mean() / image.mean():.4f}")
    assert relative.mean() < 0.01, relative.mean()
