#!/usr/bin/env bash
# The GPU benchmarks of BENCHMARKS.md ("wgpu rasterizer"), as run on the device machine (an
# NVIDIA H100): the Vulkan loader unpacked from .gl/ (see the device notes), the release binary
# built elsewhere and carried as target/release/isotherm, gsplat installed from carried wheels
# (.wheels/), and the SLAM map of desk-halfsphere-fast in .bench/. Every table goes to $OUT.
#
#   benches/device_gpu.sh [all]    # raster, slam, gsplat, trgs in that order (one 10-minute call)
#   benches/device_gpu.sh raster   # the wgpu rasterizer (and the CPU one on the same machine)
#   benches/device_gpu.sh slam     # PI-EAT-SLAM on wgpu, desk-halfsphere-fast (320×256)
#   benches/device_gpu.sh gsplat   # gsplat on the same maps and views, our wgpu timed in the same run
#   benches/device_gpu.sh trgs     # TRGS-SLAM on wgpu, 60 frames of a 320×256 walk at 160×128
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/isotherm-gpu}
mkdir -p "$OUT"
B=$PWD/target/release/isotherm

. benches/device_env.sh

export PATH=/opt/torch/.venv/bin:$PATH MAX_JOBS=16 TORCH_CUDA_ARCH_LIST=9.0 PYTHONUNBUFFERED=1

raster() {
    timeout 150 "$B" bench-rasterizer --backend wgpu --scenes surface --counts 30000,200000,1000000 --runs 7 \
        > "$OUT/raster_wgpu.md" 2> "$OUT/raster_wgpu.err"
    timeout 60 "$B" bench-rasterizer --backend wgpu --microbolometer --runs 7 > "$OUT/microbolometer_wgpu.md" 2>&1
    timeout 60 "$B" bench-rasterizer --backend cpu --scenes surface --counts 30000 --runs 3 \
        > "$OUT/raster_cpu.md" 2> "$OUT/raster_cpu.err"
}

gsplat() {
    timeout 300 python benches/gsplat_same_map.py --wheels .wheels --compile-only > "$OUT/gsplat_compile.txt" 2>&1
    timeout 200 python benches/gsplat_same_map.py --wheels .wheels --isotherm "$B" --runs 7 --out "$OUT/gsplat.json" \
        synthetic:surface:30000:320x256 synthetic:surface:200000:320x256 \
        synthetic:surface:30000:640x512 synthetic:surface:200000:640x512 \
        map:.bench/desk-halfsphere-fast.ply:.bench/desk-halfsphere-fast.view.json \
        > "$OUT/gsplat.md" 2> "$OUT/gsplat.err"
}

slam() {
    timeout 90 "$B" generate scenarios/thermal-depth/desk-halfsphere-fast.toml --out /tmp/seq-desk --no-rosbag \
        --no-ground-truth-images --force > "$OUT/generate.txt" 2>&1
    timeout 120 "$B" bench-slam /tmp/seq-desk --backend wgpu --runs 1 > "$OUT/slam_pi_eat_wgpu.md" 2>&1
}

trgs() {
    timeout 60 "$B" generate scenarios/thermal-inertial-stress/time-offset-5ms.toml --out /tmp/seq-ti --no-rosbag \
        --no-ground-truth-images --force >> "$OUT/generate.txt" 2>&1
    timeout 120 "$B" bench-slam /tmp/seq-ti --system trgs --backend wgpu --runs 1 --set max_frames=60 \
        > "$OUT/slam_trgs_wgpu.md" 2>&1
    # The CPU backend on the same machine and frames (2 threads, as the issue's CPU goals), the
    # baseline of the ratio.
    timeout 150 "$B" --threads 2 bench-slam /tmp/seq-ti --system trgs --backend cpu --runs 1 --set max_frames=60 \
        > "$OUT/slam_trgs_cpu.md" 2>&1
}

all() {
    raster
    slam
    gsplat
    trgs
}

"${1:-all}"
