#!/usr/bin/env python3
"""Times gsplat on the same map and view as isotherm's wgpu rasterizer; prints the ratio.

What it measures, per case (a map + one view):
  * ours: `isotherm bench-rasterizer --backend wgpu --map M --view-json V --runs R --json O`,
    whose medians `forward_ms` and `forward_backward_ms` (plus `visible`, `entries`,
    `adapter`) are read from O;
  * gsplat (`gsplat.rasterization`, CUDA): the forward alone, and the forward plus the backward
    of loss = (render * w).sum(), w fixed seeded random per-pixel weights over both channels
    (intensity and depth), with gradients w.r.t. means, quats, log-scales, opacity logits,
    intensities and the 4x4 view matrix (the pose gradient). The activations (exp, sigmoid)
    are inside the timed graph, as in a training step. Settings that match ours: single
    channel colours [N, 1] (sh_degree=None), render_mode="RGB+D" (accumulated, un-normalised
    camera z, as our α-blended depth; alpha comes out too), near_plane=0.01, eps2d=0.3,
    radius_clip=0, rasterize_mode="classic", tile_size=16, pinhole. Both packed=False and
    packed=True are timed; the faster (by forward + backward) goes in the table, labelled.

How: median of R runs after 3 warm-ups, each run bracketed by torch.cuda.synchronize() and
time.perf_counter() (the table); CUDA-event times are recorded as well (the JSON). The
forward runs with autograd on (it keeps what the backward needs, as ours does).

Caveat: our wgpu timing goes through the Rasterizer trait, so it includes uploading the map
from the host and reading the images (and, for the backward, the gradients) back, while
gsplat's tensors stay on the GPU. The ratio is therefore an upper bound on the kernel gap.
A sanity check prints the number of visible Gaussians on each side (gsplat: radii > 0).

Cases:  synthetic:SCENE:N:WxH   (the binary writes the case: --write-case DIR --scene SCENE ...)
        map:PATH.ply:VIEW.json  (an existing map, e.g. from `isotherm slam`, and a view file)
view.json: {"width","height","fx","fy","cx","cy","camera_from_world": 4x4 row-major}, camera
optical frame (x right, y down, z forward), pixel centres at integer + 0.5 — gsplat's viewmat.

Usage:  python3 benches/gsplat_same_map.py --isotherm target/release/isotherm --runs 7 \
            [--wheels .wheels] [--out results.json] synthetic:surface:30000:320x256 ...
`--wheels DIR` unpacks the carried wheels (gsplat and its pure-Python deps, see
.wheels/README) into a cache folder and imports from there, so no pip is needed.
`--gsplat-only` skips the binary (map: cases only). Needs numpy; torch + gsplat for timing.
The first gsplat call JIT-compiles its CUDA extension (minutes; cached in ~/.cache).
"""

import argparse
import gzip
import hashlib
import importlib.util
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

SH_C0 = 0.28209479177387814
PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "<i2", "int16": "<i2",
             "ushort": "<u2", "uint16": "<u2", "int": "<i4", "int32": "<i4", "uint": "<u4",
             "uint32": "<u4", "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8"}
REQUIRED = ["x", "y", "z", "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
WARMUPS = 3


class Fail(Exception):
    """An error reported as one clear line, exit status 1."""


def atomic_write(path, text):
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_ply(path):
    """Our PLY map -> dict of float32 numpy arrays (means, quats, log_scales, opacity_logits, intensity)."""
    import numpy as np

    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply") or end < 0:
        raise Fail(f"{path}: not a PLY file (no 'ply' magic or no end_header line)")
    props, count, in_vertex = [], None, False
    for n, line in enumerate(data[:end].decode("ascii", "replace").splitlines(), 1):
        f = line.split()
        if f[:1] == ["format"] and f[1:2] != ["binary_little_endian"]:
            raise Fail(f"{path}: line {n}: format {f[1:2]} not supported (binary_little_endian only)")
        if f[:1] == ["element"] and len(f) == 3:
            in_vertex = f[1] == "vertex"
            if in_vertex:
                count = int(f[2])
            elif count is None and int(f[2]) > 0:
                raise Fail(f"{path}: element {f[1]} before vertex is not supported")
        elif f[:1] == ["property"] and in_vertex:
            if f[1] == "list" or f[1] not in PLY_TYPES:
                raise Fail(f"{path}: line {n}: property type {f[1]} not supported")
            props.append((f[2], PLY_TYPES[f[1]]))
    if count is None:
        raise Fail(f"{path}: no vertex element")
    dtype = np.dtype(props)
    body = len(data) - (end + 11)
    if body < count * dtype.itemsize:
        raise Fail(f"{path}: truncated: {count} vertices need {count * dtype.itemsize} bytes, found {body}")
    names = set(dtype.names)
    missing = [r for r in REQUIRED if r not in names]
    if missing:
        raise Fail(f"{path}: missing propert{'y' if len(missing) == 1 else 'ies'} {' '.join(missing)}")
    v = np.frombuffer(data, dtype=dtype, count=count, offset=end + 11)
    col = lambda *ks: np.stack([v[k].astype(np.float32) for k in ks], axis=-1)
    if "intensity" in names:
        intensity = v["intensity"].astype(np.float32)
    else:
        dc = [k for k in ("f_dc_0", "f_dc_1", "f_dc_2") if k in names]
        print(f"warning: {path} has no 'intensity' property; using {SH_C0:.7f}*mean(f_dc)+0.5"
              + ("" if dc else " (no f_dc either: 0.5)"), file=sys.stderr)
        intensity = (SH_C0 * col(*dc).mean(axis=1) + 0.5).astype(np.float32) if dc else np.full(count, 0.5, np.float32)
    return {"means": col("x", "y", "z"), "quats": col("rot_0", "rot_1", "rot_2", "rot_3"),
            "log_scales": col("scale_0", "scale_1", "scale_2"), "opacity_logits": v["opacity"].astype(np.float32),
            "intensity": intensity}


def read_view(path):
    try:
        v = json.loads(Path(path).read_text())
        view = {k: float(v[k]) for k in ("fx", "fy", "cx", "cy")}
        view["width"], view["height"] = int(v["width"]), int(v["height"])
        m = [[float(x) for x in row] for row in v["camera_from_world"]]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise Fail(f"{path}: bad view file ({type(e).__name__}: {e}); expected width, height, fx, fy, cx, cy, "
                   "camera_from_world (4x4 row-major)")
    if len(m) != 4 or any(len(r) != 4 for r in m) or not all(math.isfinite(x) for r in m for x in r):
        raise Fail(f"{path}: camera_from_world must be a finite 4x4 matrix")
    view["camera_from_world"] = m
    return view


def parse_case(text):
    if text.startswith("synthetic:"):
        parts = text.split(":")
        try:
            _, scene, n, res = parts
            w, h = res.lower().split("x")
            n, w, h = int(n), int(w), int(h)
            assert n > 0 and w > 0 and h > 0 and scene
        except (ValueError, AssertionError):
            raise Fail(f"bad case '{text}': expected synthetic:SCENE:N:WxH, e.g. synthetic:surface:30000:320x256")
        return {"case": text, "kind": "synthetic", "scene": scene, "count": n, "width": w, "height": h}
    if text.startswith("map:"):
        ply, sep, view = text[4:].rpartition(":")
        if not sep or not ply or not view:
            raise Fail(f"bad case '{text}': expected map:PATH.ply:VIEW.json")
        for p in (ply, view):
            if not Path(p).is_file():
                raise Fail(f"case '{text}': no such file {p}")
        return {"case": text, "kind": "map", "ply": ply, "view": view}
    raise Fail(f"bad case '{text}': expected synthetic:SCENE:N:WxH or map:PATH.ply:VIEW.json")


def run_binary(binary, args, what):
    cmd = [binary, *map(str, args)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise Fail(f"cannot run {binary}: {e}")
    if r.returncode != 0:
        raise Fail(f"{what} failed (exit {r.returncode}): {' '.join(cmd)}\n{(r.stderr or r.stdout).strip()[-2000:]}")
    return r


def wgpu_times(binary, ply, view, runs, work):
    out = Path(work) / f"wgpu-{os.getpid()}-{time.time_ns()}.json"
    run_binary(binary, ["bench-rasterizer", "--backend", "wgpu", "--map", ply, "--view-json", view,
                        "--runs", runs, "--json", out], "wgpu bench")
    try:
        res = json.loads(out.read_text())
        keys = {k: res[k] for k in ("forward_ms", "forward_backward_ms", "visible", "entries", "adapter")}
    except (OSError, ValueError, KeyError) as e:
        raise Fail(f"wgpu bench wrote no usable {out} ({type(e).__name__}: {e})")
    return {**res, **keys}


def add_wheels(folder):
    """Unpacks every wheel in `folder` into a cache dir, puts it first on sys.path (and ninja on PATH)."""
    wheels = sorted(Path(folder).glob("*.whl"))
    if not wheels:
        raise Fail(f"--wheels {folder}: no .whl files there")
    tag = "-".join(f"{w.name}:{w.stat().st_size}" for w in wheels)
    digest = hashlib.sha256(tag.encode()).hexdigest()[:16]
    dest = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "isotherm-gsplat" / digest
    if not (dest / ".done").exists():
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".unpack-", dir=dest.parent))
        for w in wheels:
            with zipfile.ZipFile(w) as z:
                z.extractall(tmp)
        (tmp / ".done").write_text(tag)
        shutil.rmtree(dest, ignore_errors=True)
        os.replace(tmp, dest)
    sys.path.insert(0, str(dest))
    for script in dest.glob("*.data/scripts/*"):
        script.chmod(0o755)
    if shutil.which("ninja") is None:
        bins = [str(p.parent) for p in dest.glob("*.data/scripts/ninja")]
        os.environ["PATH"] = os.pathsep.join(bins + [os.environ.get("PATH", "")])


def load_prebuilt(folder, torch):
    """Uses `folder`/gsplat_cuda.so[.gz] (a JIT build carried back, tagged by gsplat_cuda.json) as gsplat.csrc."""
    tag_path = Path(folder) / "gsplat_cuda.json"
    src = next((p for p in (Path(folder) / "gsplat_cuda.so", Path(folder) / "gsplat_cuda.so.gz") if p.exists()), None)
    if src is None or not tag_path.exists():
        return
    tag = json.loads(tag_path.read_text())
    if tag.get("torch") != torch.__version__ or tag.get("cuda") != torch.version.cuda:
        print(f"note: ignoring {src} (built for torch {tag.get('torch')}, CUDA {tag.get('cuda')})", file=sys.stderr)
        return
    so = src
    if src.suffix == ".gz":
        so = Path(sys.path[0]) / "gsplat_cuda.so"
        if not so.exists():
            with gzip.open(src) as f, open(f"{so}.tmp", "wb") as g:
                shutil.copyfileobj(f, g)
            os.replace(f"{so}.tmp", so)
    spec = importlib.util.spec_from_file_location("gsplat_cuda", so)  # PyInit_gsplat_cuda, the JIT's name
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules["gsplat.csrc"] = module  # gsplat/cuda/_backend.py tries `from gsplat import csrc` first
    print(f"using the prebuilt gsplat CUDA extension {src} (no JIT compile)", file=sys.stderr)


def import_gsplat(wheels):
    if wheels:
        add_wheels(wheels)
    hint = ("install the carried wheels: pip install --no-index --no-deps --find-links .wheels .wheels/*.whl "
            "(see .wheels/README), or pass --wheels .wheels")
    try:
        import torch
    except ImportError as e:
        raise Fail(f"cannot import torch ({e}); gsplat needs torch with CUDA — run on the GPU machine "
                   "(/opt/torch/.venv/bin/python)")
    if wheels:
        try:
            load_prebuilt(wheels, torch)
        except Exception as e:  # a stale or broken build: fall back to gsplat's own JIT
            print(f"note: prebuilt gsplat extension not used ({type(e).__name__}: {e})", file=sys.stderr)
            sys.modules.pop("gsplat.csrc", None)
    try:
        import gsplat
    except Exception as e:  # ImportError, or a missing dependency of gsplat
        raise Fail(f"cannot import gsplat ({type(e).__name__}: {e}); {hint}")
    if not torch.cuda.is_available():
        raise Fail(f"torch {torch.__version__} sees no CUDA device")
    return torch, gsplat


def gsplat_times(torch, gsplat, m, view, runs, packed, seed):
    dev = torch.device("cuda")
    t = lambda a: torch.tensor(a, device=dev, dtype=torch.float32)
    leaves = {"means": t(m["means"]), "quats": t(m["quats"]), "log_scales": t(m["log_scales"]),
              "opacity_logits": t(m["opacity_logits"]), "colors": t(m["intensity"][:, None]),
              "viewmats": t([view["camera_from_world"]])}  # [C=1, 4, 4], world -> camera
    for x in leaves.values():
        x.requires_grad_(True)
    ks = t([[[view["fx"], 0.0, view["cx"]], [0.0, view["fy"], view["cy"]], [0.0, 0.0, 1.0]]])
    w, h = view["width"], view["height"]
    gen = torch.Generator(device=dev).manual_seed(seed)
    weights = torch.randn((1, h, w, 2), generator=gen, device=dev) / (w * h)

    def forward():
        return gsplat.rasterization(
            leaves["means"], leaves["quats"], leaves["log_scales"].exp(), torch.sigmoid(leaves["opacity_logits"]),
            leaves["colors"], leaves["viewmats"], ks, w, h, near_plane=0.01, far_plane=1e10, radius_clip=0.0,
            eps2d=0.3, sh_degree=None, packed=packed, tile_size=16, render_mode="RGB+D", sparse_grad=False,
            absgrad=False, rasterize_mode="classic", camera_model="pinhole")

    def step(backward):
        for x in leaves.values():
            x.grad = None
        torch.cuda.synchronize()
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        t0 = time.perf_counter()
        start.record()
        render, alpha, meta = forward()
        if backward:
            (render * weights).sum().backward()
        end.record()
        torch.cuda.synchronize()
        return (time.perf_counter() - t0) * 1e3, start.elapsed_time(end), render, alpha, meta

    out = {"packed": packed}
    for label, backward in (("forward", False), ("forward_backward", True)):
        for _ in range(WARMUPS):
            step(backward)
        samples = [step(backward) for _ in range(runs)]
        out[f"{label}_ms"] = statistics.median(s[0] for s in samples)
        out[f"{label}_event_ms"] = statistics.median(s[1] for s in samples)
        out[f"{label}_samples_ms"] = [round(s[0], 4) for s in samples]
    _, _, render, alpha, meta = samples[-1]
    radii = meta["radii"]
    out["visible"] = int((radii > 0).all(dim=-1).sum().item() if radii.dim() >= 2 and radii.shape[-1] == 2
                         else (radii > 0).sum().item())
    out["entries"] = int(meta["isect_ids"].numel())
    missing = [k for k, x in leaves.items() if x.grad is None or not torch.isfinite(x.grad).all()]
    if missing:
        raise Fail(f"gsplat backward gave no finite gradient for {', '.join(missing)}")
    out["pose_grad_norm"] = float(leaves["viewmats"].grad.norm())
    out["mean_intensity"] = float(render[..., 0].mean())
    out["mean_alpha"] = float(alpha.mean())
    return out


def fmt(x, spec=".2f"):
    return "—" if x is None else format(x, spec)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("cases", nargs="*", metavar="CASE")
    ap.add_argument("--isotherm", help="path to the isotherm binary (built with the wgpu backend)")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--out", help="write all numbers to this JSON file (tmp + rename)")
    ap.add_argument("--gsplat-only", action="store_true", help="skip the isotherm binary (map: cases only)")
    ap.add_argument("--wheels", help="folder of carried wheels to import gsplat from (e.g. .wheels)")
    ap.add_argument("--packed", choices=["both", "false", "true"], default="both")
    ap.add_argument("--work-dir", help="where synthetic cases and the binary's JSON go (default: a new temp dir)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--compile-only", action="store_true", help="only build (or load) gsplat's CUDA extension, then exit")
    a = ap.parse_args(argv)
    if a.compile_only:
        torch, gsplat = import_gsplat(a.wheels)
        t0 = time.perf_counter()
        from gsplat.cuda._backend import _C
        if _C is None:
            raise Fail("gsplat's CUDA extension did not build (no CUDA toolkit found? set CUDA_HOME)")
        print(f"gsplat {gsplat.__version__} CUDA extension ready in {time.perf_counter() - t0:.1f} s")
        return 0
    if not a.cases:
        raise Fail("no CASE given (synthetic:SCENE:N:WxH or map:PATH.ply:VIEW.json)")
    if a.runs < 1:
        raise Fail("--runs must be at least 1")
    cases = [parse_case(c) for c in a.cases]
    if a.gsplat_only:
        if any(c["kind"] != "map" for c in cases):
            raise Fail("--gsplat-only needs map: cases (synthetic cases are written by the binary)")
    else:
        if not a.isotherm:
            raise Fail("--isotherm PATH_TO_BINARY is required (or --gsplat-only with map: cases)")
        if not (os.path.isfile(a.isotherm) and os.access(a.isotherm, os.X_OK)):
            raise Fail(f"isotherm binary not found or not executable: {a.isotherm}")
        a.isotherm = os.path.abspath(a.isotherm)
    try:
        import numpy  # noqa: F401
    except ImportError:
        raise Fail("numpy is required (pip install numpy)")
    work = Path(a.work_dir or tempfile.mkdtemp(prefix="gsplat-same-map-"))
    work.mkdir(parents=True, exist_ok=True)

    # 1. Cases on disk and loaded (the binary writes the synthetic ones).
    for i, c in enumerate(cases):
        if c["kind"] == "synthetic":
            d = work / f"case{i}-{c['scene']}-{c['count']}-{c['width']}x{c['height']}"
            d.mkdir(parents=True, exist_ok=True)
            run_binary(a.isotherm, ["bench-rasterizer", "--write-case", d, "--scene", c["scene"], "--count", c["count"],
                                    "--width", c["width"], "--height", c["height"]], f"writing case {c['case']}")
            c["ply"], c["view"] = str(d / "map.ply"), str(d / "view.json")
        c["map"], c["view_data"] = read_ply(c["ply"]), read_view(c["view"])
        c["n"] = len(c["map"]["means"])
        print(f"case {c['case']}: {c['n']} Gaussians, {c['view_data']['width']}x{c['view_data']['height']} ({c['ply']})",
              file=sys.stderr)

    # 2. gsplat importable (fails here, before the long runs, with the install hint).
    torch, gsplat = import_gsplat(a.wheels)
    gpu = torch.cuda.get_device_name()
    print(f"torch {torch.__version__} (CUDA {torch.version.cuda}), gsplat {gsplat.__version__}, {gpu}", file=sys.stderr)
    print("first gsplat call JIT-compiles its CUDA extension if not cached (minutes)...", file=sys.stderr)

    # 3. Time both, case by case.
    results, adapters = [], set()
    modes = {"both": [False, True], "false": [False], "true": [True]}[a.packed]
    for c in cases:
        ours = None if a.gsplat_only else wgpu_times(a.isotherm, c["ply"], c["view"], a.runs, work)
        if ours:
            adapters.add(str(ours["adapter"]))
        gs = [gsplat_times(torch, gsplat, c["map"], c["view_data"], a.runs, p, a.seed) for p in modes]
        best = min(gs, key=lambda g: g["forward_backward_ms"])
        ratio = ours["forward_backward_ms"] / best["forward_backward_ms"] if ours else None
        results.append({"case": c["case"], "ply": c["ply"], "view": c["view"], "gaussians": c["n"],
                        "width": c["view_data"]["width"], "height": c["view_data"]["height"], "wgpu": ours,
                        "gsplat": gs, "gsplat_best_packed": best["packed"], "ratio_wgpu_over_gsplat_fwd_bwd": ratio})
        print(f"  {c['case']}: wgpu {fmt(ours and ours['forward_backward_ms'])} ms, "
              f"gsplat {best['forward_backward_ms']:.3f} ms (packed={best['packed']})", file=sys.stderr)

    # 4. Report.
    lines = ["| case | resolution | Gaussians | wgpu fwd ms | wgpu fwd+bwd ms | gsplat fwd ms | gsplat fwd+bwd ms "
             "| gsplat packed | ratio wgpu/gsplat (fwd+bwd) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        o, b = r["wgpu"], next(g for g in r["gsplat"] if g["packed"] == r["gsplat_best_packed"])
        lines.append(f"| {r['case']} | {r['width']}×{r['height']} | {r['gaussians']} | {fmt(o and o['forward_ms'])} "
                     f"| {fmt(o and o['forward_backward_ms'])} | {b['forward_ms']:.3f} | {b['forward_backward_ms']:.3f} "
                     f"| {b['packed']} | {fmt(r['ratio_wgpu_over_gsplat_fwd_bwd'], '.2f')} |")
    lines.append("")
    lines.append(f"wgpu adapter: {', '.join(sorted(adapters)) or '— (--gsplat-only)'}; GPU (torch): {gpu}; "
                 f"torch {torch.__version__} (CUDA {torch.version.cuda}); gsplat {gsplat.__version__}; "
                 f"median of {a.runs} runs after {WARMUPS} warm-ups (gsplat), perf_counter + synchronize.")
    for r in results:
        o = r["wgpu"]
        per = "; ".join(f"packed={g['packed']}: fwd {g['forward_ms']:.3f} / fwd+bwd {g['forward_backward_ms']:.3f} ms "
                        f"(events {g['forward_event_ms']:.3f} / {g['forward_backward_event_ms']:.3f})" for g in r["gsplat"])
        lines.append(f"- {r['case']}: visible Gaussians ours {fmt(o and o['visible'], 'd')} vs gsplat "
                     f"{r['gsplat'][0]['visible']} (radii > 0); tile entries ours {fmt(o and o['entries'], 'd')} vs "
                     f"gsplat {r['gsplat'][0]['entries']}; {per}")
    lines.append("Caveat: the wgpu times include the host upload of the map and the readback of images and "
                 "gradients (our Rasterizer trait); gsplat's tensors stay on the GPU.")
    print("\n".join(lines))
    if a.out:
        atomic_write(a.out, json.dumps({"gpu": gpu, "torch": torch.__version__, "torch_cuda": torch.version.cuda,
                                        "gsplat": gsplat.__version__, "runs": a.runs, "warmups": WARMUPS,
                                        "seed": a.seed, "cases": results}, indent=2) + "\n")
        print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Fail as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)
