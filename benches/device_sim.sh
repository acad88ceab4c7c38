#!/usr/bin/env bash
# The simulator's wgpu backend on the device machine (BENCHMARKS.md, "Simulator on the GPU"; an
# NVIDIA H100): the Vulkan loader unpacked from .gl/ (see the device notes), the release binary
# built elsewhere and carried as target/release/isotherm, and the release build of
# tests/gpu_simulator.rs carried as .devbin/gpu_simulator. Every table goes to $OUT.
#
#   benches/device_sim.sh    # equality on the NVIDIA driver, throughput, generate --count
#
# BASELINES="a b" (binaries carried under .devbin/) adds each one's throughput table (BASE_FRAMES
# frames a run, default 30), measured on the same machine in the same call (bench_<name>.md),
# for same-machine ratios; ROUNDS=n repeats the binary's and the baselines' tables n times,
# alternating (bench_wgpu_<round>.md, bench_<name>_<round>.md); B=path runs another binary than
# target/release/isotherm (a stripped copy fits the carry limit better). A carried
# .devbin/sim_unit (the simulator crate's unit tests) runs its camera-protocol tests on the
# NVIDIA driver.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/isotherm-sim-gpu}
mkdir -p "$OUT"
B=${B:-$PWD/target/release/isotherm}

. benches/device_env.sh

# The CPU–GPU equality test of CI, here on the NVIDIA driver instead of lavapipe.
timeout 120 .devbin/gpu_simulator --test-threads 1 --nocapture > "$OUT/equality.txt" 2>&1
echo "equality rc $?" >> "$OUT/equality.txt"
if [ -x .devbin/sim_unit ]; then
    timeout 60 .devbin/sim_unit thermal_camera --test-threads 1 > "$OUT/protocol.txt" 2>&1
    echo "protocol rc $?" >> "$OUT/protocol.txt"
fi
# Throughput: the wgpu backend and the CPU backend on all of this machine's cores, runs
# alternating, medians of 3 (no ground-truth images, no bag: the bench's settings).
for round in $(seq "${ROUNDS:-1}"); do
    timeout 330 "$B" bench --backend wgpu --resolutions 640x512,320x256 --frames 60 --runs 3 > "$OUT/bench_wgpu_$round.md" 2>&1
    echo "bench rc $?" >> "$OUT/bench_wgpu_$round.md"
    for base in ${BASELINES:-}; do
        timeout 200 ".devbin/$base" bench --backend wgpu --resolutions 640x512,320x256 --frames "${BASE_FRAMES:-30}" --runs 3 \
            > "$OUT/bench_${base}_$round.md" 2>&1
        echo "bench rc $?" >> "$OUT/bench_${base}_$round.md"
    done
done
# Large-scale generation through the GPU: four 10 s quickstart sequences with every output.
{ time timeout 120 "$B" generate scenarios/quickstart.toml --out /tmp/batch --count 4 --backend wgpu --no-rosbag; } \
    > "$OUT/generate_count.txt" 2>&1
echo "generate rc $?" >> "$OUT/generate_count.txt"
# One 30 s thermal-inertial sequence at 640×512 with every output (ground-truth EXRs, the bag).
{ time timeout 150 "$B" generate scenarios/thermal-inertial/indoor-walk-medium.toml --out /tmp/walk --backend wgpu --force; } \
    > "$OUT/generate_walk.txt" 2>&1
echo "generate rc $?" >> "$OUT/generate_walk.txt"
