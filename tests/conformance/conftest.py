"""Shared helpers: run the isotherm binary, read sequences."""
import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

BIN = os.environ.get("ISOTHERM_BIN", str(Path(__file__).resolve().parents[2] / "target/release/isotherm"))


def isotherm(*args):
    """Runs the CLI and returns stdout; fails the test with stderr on error."""
    result = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return result.stdout


def band_radiance(temperatures_k, band_um=(8.0, 14.0)):
    """L(T) and dL/dT from `isotherm radiance`."""
    out = isotherm("radiance", *temperatures_k, "--band-um", *band_um)
    rows = [list(map(float, line.split())) for line in out.strip().splitlines()]
    return np.array([r[1] for r in rows]), np.array([r[2] for r in rows])


def generate(tmp_path, scenario_text, *extra, files=None):
    """Writes a scenario (and extra files) into tmp_path and generates a sequence from it."""
    for name, text in (files or {}).items():
        (tmp_path / name).write_text(text)
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(scenario_text)
    out = tmp_path / "seq"
    isotherm("generate", scenario, "--out", out, "--force", *extra)
    return out


def read_euroc_imu(path):
    data = np.loadtxt(path, delimiter=",", comments="#")
    return data[:, 0].astype(np.int64), data[:, 1:4], data[:, 4:7]


def read_exr(path):
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return np.array(f.channels()["Y"].pixels, dtype=np.float32)


@pytest.fixture(scope="session")
def repo_root():
    return Path(__file__).resolve().parents[2]


def batch_scenario(name, duration_s, width, height):
    """A small office-orbit scenario (no bag) for batch-generation tests."""
    return f"""
name = "{name}"
seed = 1
duration_s = {duration_s}
[scene]
file = "builtin:office"
[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 12.0
[camera]
rate_hz = 20.0
width = {width}
height = {height}
[output]
rosbag = false
"""
