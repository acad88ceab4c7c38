#!/usr/bin/env bash
# Makes .bench/ for benches/device_gpu.sh: PI-EAT-SLAM's map of desk-halfsphere-fast (seed of the
# scenario, CPU backend) as desk-halfsphere-fast.ply, and the view of its middle frame as
# desk-halfsphere-fast.view.json (intrinsics from the sequence's calibration, camera_from_world
# from trajectory.tum). About 6 minutes on the 2-core VM.
#
#   benches/make_bench_map.sh [target/release/isotherm]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-target/release/isotherm}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$B" generate scenarios/thermal-depth/desk-halfsphere-fast.toml --out "$work/seq" --no-rosbag --no-ground-truth-images --force
"$B" slam "$work/seq" --out "$work/slam"
mkdir -p .bench
python3 - "$work" <<'PY'
import json, re, sys
work = sys.argv[1]
cal = open(f"{work}/seq/calibration.yaml").read()
def numbers(key):  # a YAML list of numbers under `key:` in cam0, flow or block style
    m = re.search(rf"{key}:\s*\[([^\]]*)\]", cal) or re.search(rf"{key}:\s*\n((?:\s*- [-+0-9.eE]+\n)+)", cal)
    return [float(x) for x in re.findall(r"[-+]?[0-9][-+0-9.eE]*", m.group(1))]
fx, fy, cx, cy = numbers("intrinsics")
width, height = (int(v) for v in numbers("resolution"))
poses = [l.split() for l in open(f"{work}/slam/trajectory.tum") if l.strip() and not l.startswith("#")]
t, px, py, pz, qx, qy, qz, qw = (float(v) for v in poses[len(poses) // 2])
r = [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
     [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
     [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]
rt = [[r[j][i] for j in range(3)] for i in range(3)]  # camera_from_world = (Rᵀ, −Rᵀ·p)
tr = [-sum(rt[i][j] * p for j, p in enumerate((px, py, pz))) for i in range(3)]
view = {"width": width, "height": height, "fx": fx, "fy": fy, "cx": cx, "cy": cy,
        "camera_from_world": [rt[0] + [tr[0]], rt[1] + [tr[1]], rt[2] + [tr[2]], [0.0, 0.0, 0.0, 1.0]]}
json.dump(view, open(".bench/desk-halfsphere-fast.view.json", "w"), indent=1)
print(f"view of frame {len(poses) // 2} (t = {t:.3f} s)")
PY
cp "$work/slam/map.ply" .bench/desk-halfsphere-fast.ply
ls -la .bench
