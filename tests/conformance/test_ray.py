"""The Ray driver (tools/isotherm_ray.py) on a local Ray cluster started here: a 4-sequence
set generated over Ray is byte-identical to the serial run, and a sharded `run` gives the
same verdicts as a serial one."""
import json
import os
import shutil
import tempfile
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import BIN, batch_scenario

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent

SCENARIO = batch_scenario("raybatch", 0.3, 64, 48)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    # Short paths: Ray's AF_UNIX sockets live under --temp-dir and must fit in 107 bytes.
    home = Path(tempfile.mkdtemp(prefix="isoray-", dir="/tmp"))
    env = {**os.environ, "HOME": str(home), "RAY_USAGE_STATS_ENABLED": "0"}
    subprocess.run([VENV_BIN / "ray", "get-auth-token", "--generate"], env=env, check=True, capture_output=True)
    port = free_port()
    start = [VENV_BIN / "ray", "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "2",
             "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", str(home / "t")]
    result = subprocess.run(start, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr + result.stdout
    yield env, f"127.0.0.1:{port}"
    subprocess.run([VENV_BIN / "ray", "stop", "--force"], env=env, capture_output=True)
    shutil.rmtree(home, ignore_errors=True)


def driver(env, address, *args):
    cmd = [sys.executable, ROOT / "tools" / "isotherm_ray.py", "--address", address, "--isotherm", BIN, *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True)


def tree(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_ray_generation_equals_the_serial_run(cluster, tmp_path):
    env, address = cluster
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO)
    result = driver(env, address, "generate", scenario, "--count", "4", "--seed-start", "3", "--out", tmp_path / "ray")
    assert result.returncode == 0, result.stderr + result.stdout
    assert "shard 1/2: exit 0" in result.stdout
    subprocess.run([BIN, "generate", scenario, "--count", "4", "--seed-start", "3", "--out", tmp_path / "serial"], check=True, capture_output=True)
    ray_tree, serial_tree = tree(tmp_path / "ray"), tree(tmp_path / "serial")
    assert sorted({k.split("/")[0] for k in ray_tree}) == ["raybatch-3", "raybatch-4", "raybatch-5", "raybatch-6"]
    assert ray_tree == serial_tree
    # Resumable: a second pass finds everything complete.
    again = driver(env, address, "generate", scenario, "--count", "4", "--seed-start", "3", "--out", tmp_path / "ray")
    assert again.returncode == 0 and tree(tmp_path / "ray") == serial_tree


def test_ray_run_gives_the_serial_verdicts(cluster, tmp_path):
    env, address = cluster
    files = [ROOT / "scenarios" / "selftest" / f for f in ("perfect.toml", "noise.toml", "crash.toml")]
    result = driver(env, address, "run", *files, "--out", tmp_path / "ray", "--cache", tmp_path / "cache")
    assert result.returncode == 2, result.stderr + result.stdout  # the crash scenario is an ERROR
    serial = subprocess.run([BIN, "run", *files, "--out", tmp_path / "serial", "--cache", tmp_path / "cache"], capture_output=True)
    assert serial.returncode == 2
    verdicts = lambda d: {s["name"]: (s["verdict"], s["metrics"].get("ate_rmse_m", {}).get("mean"))
                          for s in json.loads((d / "summary.json").read_text())["scenarios"]}
    assert verdicts(tmp_path / "ray") == verdicts(tmp_path / "serial")
    assert (tmp_path / "ray" / "report.html").is_file() and (tmp_path / "ray" / "junit.xml").is_file()
