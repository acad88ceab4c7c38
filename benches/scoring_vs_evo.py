#!/usr/bin/env python3
"""Benchmark: `isotherm score` against evo (`evo_ape` + `evo_rpe`) on the same 100k-pose TUM
pair, side by side in one run. Both compute an SE(3)-aligned ATE and a 1-frame RPE from the
files, end to end (process start, parsing, alignment, metrics). Prints medians of --runs runs
and the ratio, as a Markdown table row for BENCHMARKS.md.

    .venv/bin/python benches/scoring_vs_evo.py [--poses 100000] [--runs 5]
"""
import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]


def write_tum(path, t, p, r):
    q = r.as_quat()
    data = np.column_stack([t, p, q])
    np.savetxt(path, data, fmt=["%.9f"] + ["%.9f"] * 3 + ["%.12f"] * 4)


def timed(cmd, env):
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - start


def evo_in_process(ref, est):
    """evo's Python API without interpreter start-up: read, associate, align, APE, RPE."""
    from evo.core import metrics, sync
    from evo.tools import file_interface

    start = time.perf_counter()
    traj_ref = file_interface.read_tum_trajectory_file(str(ref))
    traj_est = file_interface.read_tum_trajectory_file(str(est))
    traj_ref, traj_est = sync.associate_trajectories(traj_ref, traj_est)
    traj_est.align(traj_ref)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((traj_ref, traj_est))
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, 1, metrics.Unit.frames)
    rpe.process_data((traj_ref, traj_est))
    ape.get_all_statistics(), rpe.get_all_statistics()
    return time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100_000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--isotherm", default=str(ROOT / "target/release/isotherm"))
    a = ap.parse_args()
    bindir = Path(sys.executable).parent
    env = {**os.environ, "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rng = np.random.default_rng(1)
        t = np.arange(a.poses) / 200.0
        p = np.stack([np.cos(0.05 * t), np.sin(0.07 * t), 0.1 * np.sin(0.3 * t)], axis=1) * 10
        r = Rotation.from_euler("zyx", np.stack([0.05 * t, 0.1 * np.sin(t), 0.1 * np.cos(t)], axis=1))
        write_tum(tmp / "ref.tum", t, p, r)
        write_tum(tmp / "est.tum", t, p + rng.normal(0, 0.01, p.shape), r * Rotation.from_rotvec(rng.normal(0, 0.01, (a.poses, 3))))
        ours = [a.isotherm, "score", "--reference", tmp / "ref.tum", "--estimate", tmp / "est.tum", "--align", "se3", "--rpe-delta", "1f"]
        evo_ape = [bindir / "evo_ape", "tum", tmp / "ref.tum", tmp / "est.tum", "-a", "--no_warnings"]
        evo_rpe = [bindir / "evo_rpe", "tum", tmp / "ref.tum", tmp / "est.tum", "-a", "--delta", "1", "--delta_unit", "f", "--no_warnings"]
        timed(ours, env)  # warm the file cache
        ours_s, evo_s, api_s = [], [], []
        for _ in range(a.runs):
            ours_s.append(timed(ours, env))
            evo_s.append(timed(evo_ape, env) + timed(evo_rpe, env))
            api_s.append(evo_in_process(tmp / "ref.tum", tmp / "est.tum"))
    mo, me, ma = statistics.median(ours_s), statistics.median(evo_s), statistics.median(api_s)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    print("| poses | isotherm score (ATE+RPE), median s | evo_ape + evo_rpe CLIs, median s | ratio | evo Python API in-process, median s | ratio |")
    print("|---|---|---|---|---|---|")
    print(f"| {a.poses} | {mo:.3f} | {me:.2f} | {me / mo:.0f}× | {ma:.2f} | {ma / mo:.0f}× |")
    print(f"runs, s: isotherm {', '.join(f'{x:.3f}' for x in ours_s)}; evo CLIs {', '.join(f'{x:.2f}' for x in evo_s)}; evo API {', '.join(f'{x:.2f}' for x in api_s)}")


if __name__ == "__main__":
    main()
