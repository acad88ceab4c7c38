"""ATE and RPE against evo (PyPI `evo`, the reference tool) on the same TUM files.

Both tools read the same files: a smooth reference trajectory and an estimate that is the
reference under an unknown similarity, with translation and rotation noise. We run the
`evo_ape` / `evo_rpe` command-line tools with `--save_results` and compare every statistic
with `isotherm score --reference ... --json` to 1e-6 relative.
"""
import json
import os
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import BIN

EVO_DIR = Path(os.environ.get("VIRTUAL_ENV", Path(__file__).resolve().parents[2] / ".venv")) / "bin"
STATS = ["rmse", "mean", "median", "std", "min", "max"]


def write_tum(path, stamps_s, positions, rotations):
    quats = rotations.as_quat()  # x y z w
    with open(path, "w") as f:
        for t, p, q in zip(stamps_s, positions, quats):
            f.write(f"{t:.9f} {p[0]:.9f} {p[1]:.9f} {p[2]:.9f} {q[0]:.12f} {q[1]:.12f} {q[2]:.12f} {q[3]:.12f}\n")


def make_pair(tmp_path, scale, seed=3, n=400):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    ref_p = np.stack([2.0 * np.cos(0.4 * t), 1.5 * np.sin(0.5 * t), 1.0 + 0.3 * np.sin(1.3 * t)], axis=1)
    ref_r = Rotation.from_euler("zyx", np.stack([0.4 * t, 0.2 * np.sin(t), 0.1 * np.cos(0.7 * t)], axis=1))
    # estimate = S⁻¹ ∘ (reference + noise): an unknown frame and scale.
    s_rot = Rotation.from_euler("zyx", [0.7, -0.3, 0.2])
    s_t = np.array([0.5, -1.0, 0.25])
    noisy_p = ref_p + rng.normal(0, 0.02, ref_p.shape)
    noisy_r = ref_r * Rotation.from_rotvec(rng.normal(0, np.radians(1.5), (n, 3)))
    est_p = s_rot.inv().apply(noisy_p - s_t) / scale
    est_r = s_rot.inv() * noisy_r
    write_tum(tmp_path / "ref.tum", t, ref_p, ref_r)
    write_tum(tmp_path / "est.tum", t, est_p, est_r)
    return tmp_path / "ref.tum", tmp_path / "est.tum"


def evo(tool, ref, est, out, *args):
    cmd = [str(EVO_DIR / tool), "tum", str(ref), str(est), "--save_results", str(out), "--no_warnings", *args]
    result = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert result.returncode == 0, result.stderr + result.stdout
    with zipfile.ZipFile(out) as z:
        return json.loads(z.read("stats.json"))


def ours(tmp_path, ref, est, *args):
    out = tmp_path / "ours.json"
    result = subprocess.run([BIN, "score", "--reference", ref, "--estimate", est, "--json", out, *args], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return json.loads(out.read_text())["score"]


def assert_close(evo_stats, our_stats, what):
    for key in STATS:
        expected, actual = evo_stats[key], our_stats[key]
        assert actual == pytest.approx(expected, rel=1e-6, abs=1e-12), f"{what} {key}: evo {expected}, isotherm {actual}"


@pytest.mark.parametrize("mode,scale,evo_align", [("se3", 1.0, ["-a"]), ("sim3", 1.3, ["-as"])])
def test_ate_matches_evo(tmp_path, mode, scale, evo_align):
    ref, est = make_pair(tmp_path, scale)
    score = ours(tmp_path, ref, est, "--align", mode)
    trans = evo("evo_ape", ref, est, tmp_path / "t.zip", *evo_align, "-r", "trans_part")
    rot = evo("evo_ape", ref, est, tmp_path / "r.zip", *evo_align, "-r", "angle_deg")
    assert_close(trans, score["ate"]["translation_m"], f"ATE {mode} translation")
    assert_close(rot, score["ate"]["rotation_deg"], f"ATE {mode} rotation")
    assert trans["rmse"] > 0.02, "the noise must show up, or the comparison proves nothing"
    if mode == "sim3":
        assert score["alignment"]["scale"] == pytest.approx(scale, rel=1e-2)


@pytest.mark.parametrize("mode", ["se3", "sim3", "posyaw", "none"])
def test_scale_error_is_that_of_evos_sim3_umeyama_whatever_the_alignment(tmp_path, mode):
    from evo.core.geometry import umeyama_alignment

    ref, est = make_pair(tmp_path, 1.3)
    score = ours(tmp_path, ref, est, "--align", mode)
    ref_p, est_p = np.loadtxt(ref)[:, 1:4].T, np.loadtxt(est)[:, 1:4].T
    _, _, c = umeyama_alignment(est_p, ref_p, True)
    assert c == pytest.approx(1.3, rel=1e-2), "the estimate is the reference shrunk by 1.3"
    assert score["alignment"]["scale_error_pct"] == pytest.approx(100.0 * abs(1.0 / c - 1.0), rel=1e-6)
    if mode == "sim3":
        assert score["alignment"]["scale"] == pytest.approx(c, rel=1e-9)
    else:
        assert score["alignment"]["scale"] == 1.0


def test_ate_align_first_n_matches_evo(tmp_path):
    ref, est = make_pair(tmp_path, 1.0, seed=5)
    score = ours(tmp_path, ref, est, "--align", "se3", "--align-first-n", "60")
    trans = evo("evo_ape", ref, est, tmp_path / "t.zip", "-a", "--n_to_align", "60", "-r", "trans_part")
    assert_close(trans, score["ate"]["translation_m"], "ATE first-60 translation")


@pytest.mark.parametrize(
    "delta,unit,all_pairs",
    [("1", "f", False), ("7", "f", False), ("7", "f", True), ("0.5", "m", False), ("0.5", "m", True)],
)
@pytest.mark.parametrize("mode,scale,evo_align", [("se3", 1.0, ["-a"]), ("sim3", 1.3, ["-as"])])
def test_rpe_matches_evo(tmp_path, delta, unit, all_pairs, mode, scale, evo_align):
    ref, est = make_pair(tmp_path, scale)
    ours_args = ["--align", mode, "--rpe-delta", f"{delta}{unit}"] + (["--all-pairs"] if all_pairs else [])
    score = ours(tmp_path, ref, est, *ours_args)
    evo_args = [*evo_align, "--delta", delta, "--delta_unit", unit, "--pairs_from_reference"] + (["--all_pairs"] if all_pairs else [])
    trans = evo("evo_rpe", ref, est, tmp_path / "t.zip", *evo_args, "-r", "trans_part")
    rot = evo("evo_rpe", ref, est, tmp_path / "r.zip", *evo_args, "-r", "angle_deg")
    rpe = score["rpe"][0]
    assert_close(trans, rpe["translation_m"], f"RPE {delta}{unit} translation")
    assert_close(rot, rpe["rotation_deg"], f"RPE {delta}{unit} rotation")
