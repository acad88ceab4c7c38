#!/usr/bin/env python3
"""Fan isotherm work out over a Ray cluster (https://www.ray.io), with the CLI's own sharding
and resumability: every Ray task runs one shard (`--shard I/N`) of the same command, so a
task that dies is simply rerun, and complete sequences / finished trials are skipped.

    python tools/isotherm_ray.py [--address ADDR] [--shards N] generate SCENARIO --count 1000 --out /shared/data
    python tools/isotherm_ray.py [--address ADDR] [--shards N] run scenarios/ --out /shared/run --cache /shared/cache
    python tools/isotherm_ray.py [--address ADDR] [--shards N] sweep scenarios/stress/tau.toml --seeds 5 --out /shared/sweep

Everything after the subcommand is passed to `isotherm` unchanged. The output folder (and
the sequence cache of run/sweep) must be on a filesystem every node sees. `run` and `sweep`
end with one local `--resume` pass that judges all stored trials and writes summary.json,
junit.xml and report.html; its exit status is the driver's.

`--address` is passed to `ray.init` (default: "auto" when RAY_ADDRESS is set or a local
cluster is running, else a new local cluster).
"""
import argparse
import os
import shutil
import subprocess
import sys

import ray


@ray.remote
def isotherm_task(command):
    """Runs one isotherm shard; returns (exit status, command, last lines of output)."""
    result = subprocess.run(command, capture_output=True, text=True)
    tail = (result.stdout + result.stderr).strip().splitlines()[-20:]
    return result.returncode, command, "\n".join(tail)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--address", default=None, help="Ray cluster address (default: auto-detect or start one)")
    parser.add_argument("--shards", type=int, default=None, help="number of shards (default: the cluster's CPUs)")
    parser.add_argument("--cpus-per-shard", type=int, default=1, help="CPUs reserved (and threads used) per shard")
    parser.add_argument("--isotherm", default=shutil.which("isotherm") or "isotherm", help="path of the isotherm binary")
    parser.add_argument("command", choices=["generate", "run", "sweep"])
    parser.add_argument("args", nargs=argparse.REMAINDER, help="arguments of the isotherm subcommand")
    a = parser.parse_args(argv)
    if any(x.startswith("--shard") for x in a.args):
        parser.error("the driver chooses the shards; do not pass --shard")
    if a.command == "generate" and "--count" not in a.args:
        parser.error("generate over Ray needs --count")
    binary = os.path.abspath(a.isotherm) if os.path.exists(a.isotherm) else a.isotherm
    ray.init(address=a.address, log_to_driver=False)
    shards = a.shards or max(1, int(ray.cluster_resources().get("CPU", 1)) // a.cpus_per_shard)
    base = [binary, "--threads", str(a.cpus_per_shard), a.command, *a.args]
    tasks = [isotherm_task.options(num_cpus=a.cpus_per_shard).remote(base + ["--shard", f"{i}/{shards}"]) for i in range(shards)]
    failed = 0
    for code, command, tail in ray.get(tasks):
        shard = command[-1]
        print(f"shard {shard}: exit {code}" + (f"\n{tail}" if code != 0 else ""))
        failed += code != 0
    ray.shutdown()
    if failed:
        print(f"{failed} of {shards} shards failed; rerun the same command to resume", file=sys.stderr)
        return 1
    if a.command in ("run", "sweep"):
        return subprocess.run([binary, a.command, *a.args, "--resume"]).returncode
    return 0


if __name__ == "__main__":
    sys.exit(main())
