#!/usr/bin/env python3
"""Writes scenarios/thermal-depth-wide/ (issue 14, item 1): a generalisation suite for PI-EAT-SLAM
on settings that the eight Table I scenarios of scenarios/thermal-depth/ (on which it was tuned)
never use: shutter corrections (NUC) during motion, strong drifting fixed-pattern noise, outdoor
courtyard walks, procedural rooms, near-textureless views, 640×512, higher NETD and faster
motion. Run from the repository root:
    python3 tools/make_thermal_depth_wide_scenarios.py

Every file follows scenarios/thermal-depth/*.toml: seed 11, 4 s (6.5 s for the NUC class, so that
two corrections fall inside it), 320×256 at 30 Hz (the one 640×512 scenario at 60 Hz), τ 8 ms,
27.8 µs/row, depth on, a 200 Hz IMU, `[slam] system = "pi-eat"`, SE(3) alignment, renders scored
against the PI-EAT-preprocessed radiance, every frame tracked; ATE RMSE success 2 cm for slow
scenarios and 4 cm for the others, acceptable up to 10 cm (issue 14's acceptance).

The split (written to the folder's README.md, checked by tests/scenarios_valid.rs) is fixed
before any tuning and does not look at results: list the scenarios class by class in the order
of CLASSES, by file name within a class, and deal them alternately to tune/ and held-out/,
starting with tune/. Consecutive members of a class thus land in different halves, every class
with two or more scenarios is in both, and the halves differ in size by at most one.
"""
import textwrap
from pathlib import Path

GENERATOR = "tools/make_thermal_depth_wide_scenarios.py"
HALVES = ("tune", "held-out")

# The classes, in the split rule's order. A scenario's class is the first word of its file name.
CLASSES = {
    "nuc": "shutter corrections (NUC) that freeze the image while the camera moves",
    "fpn": "strong column/pixel fixed-pattern noise that drifts with the focal-plane temperature (no NUC)",
    "courtyard": "outdoor walks in the courtyard, facing planar facades 5 m away",
    "room": "procedural rooms (several `procedural_room.seed` values), seen from 1.2 m height",
    "textureless": "near-textureless views: blank walls and floor, smooth temperature ramps only",
    "hires": "640×512 at 60 Hz (4× the pixels, 2× the frames)",
    "netd": "higher temporal noise (NETD 70–100 mK against the suite's 40 mK)",
    "fast": "faster motion than Table I's fast (3× and 4× time)",
}



def vec(v):
    return "[" + ", ".join(f"{c:g}" if float(c) != int(c) else f"{float(c):.1f}" for c in v) + "]"


def xyz_shake(center, look_at, amplitude):
    """Table I's xyz shake (its frequencies) about another point."""
    return "\n".join(["[trajectory.xyz_shake]", f"center_m = {vec(center)}", f"look_at_m = {vec(look_at)}",
                      f"amplitude_m = {vec(amplitude)}", "frequency_hz = [0.25, 0.2, 0.3]"])


# Trajectories of scenarios/thermal-depth/ (Table I) and of the quickstart orbit.
DESK_XYZ = xyz_shake([0.5, -2.0, 1.5], [0.0, 0.0, 0.85], [0.12, 0.04, 0.06])
HALF_SPHERE = """[trajectory.half_sphere]
center_m = [0.0, 0.1, 0.9]
radius_m = 2.0
azimuth_period_s = 20.0
elevation_min_deg = 15.0
elevation_max_deg = 45.0
elevation_period_s = 10.0"""
ORBIT = """[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 20.0
phase_deg = -90.0"""
HANDHELD = (0.003, 0.3, 2.0, None)  # Table I
HANDHELD_ORBIT = (0.006, 0.6, 2.5, None)  # the quickstart orbit
GAIT = (0.012, 1.2, 2.5, 6)  # the thermal-inertial walks: gait bob and hand shake

# Strong column/pixel FPN: stress/fpn.toml's upper points (3× the default column stripes, 4× the
# per-pixel offsets); "fast" focal-plane random walk: 10× the default 0.01 K/√s.
STRONG_COLUMN_PIXEL_FPN = {"column_counts_per_k": 90.0, "pixel_counts_per_k": 48.0}
# thermal-inertial's strong FPN: every term about twice the default.
STRONG_FPN = {"column_counts_per_k": 60.0, "shading_counts_per_k": 120.0, "pixel_counts_per_k": 25.0,
              "global_counts_per_k": 160.0, "residual_counts": 4.0, "gain_sigma": 0.02}
NUC_OFF = {"enabled": False}
# The focal plane just after power-on: an 8 K warm-up with τ 20 s plus a 0.05 K/√s walk.
WARMUP_SENSOR = {"start_k": 296.0, "warmup_k": 8.0, "warmup_time_constant_s": 20.0, "random_walk_k_per_sqrt_s": 0.05}


def walk(start, heading, look_offset, speed_m_s, base_s):
    """Straight walk at constant speed, one waypoint a second of base time; each looks at its own
    position plus `look_offset` (so the view direction is constant: the spline of collinear,
    evenly spaced points is the straight line itself)."""
    lines = ["[trajectory.waypoints]"]
    for k in range(int(base_s) + 1):
        p = [start[i] + speed_m_s * k * heading[i] for i in range(3)]
        lines += ["[[trajectory.waypoints.points]]", f"t_s = {float(k):.1f}", f"position_m = {vec(p)}",
                  f"look_at_m = {vec([p[i] + look_offset[i] for i in range(3)])}"]
    return "\n".join(lines)


# Walk base time: the longest speed used (medium, 1×) over 4 s, plus a second of margin.
WALK_BASE_S = 5.0
SUNLIT_FACADE_Y = 9.75  # the sunlit facade's face (builtin:courtyard: box at y = 10, 0.5 thick)
SHADED_FACADE_X = -9.75  # the shaded facade's face (box at x = -10)

# Procedural seeds of the room class: the first four (from 1) whose rooms keep the camera at least
# 0.3 m (the depth sensor's minimum range) from every surface for trial seeds 11 and 12 (`--seeds 2`,
# as BENCHMARKS.md runs them); tests/scenarios_valid.rs checks it. Seeds 1, 2, 4 and 5 bring the
# camera's path within 0.3 m of a surface for one of those (2 and 5 inside an object). Geometry alone
# picks them: no SLAM ran on any room.
ROOM_SEEDS = (3, 6, 7, 8)

# file name → settings: `brief` (the README's table), `what` (the header: what it stresses and why),
# `issue` and `issue_figure` (issue 14's setting it reproduces and the issue's figure), the scene,
# the trajectory (`speed`, `base`, `handheld` = translation, rotation, bandwidth, components),
# `duration_s`, and where they differ from the defaults `size`, `rate_hz`, `fpn`, `sensor`, `nuc`,
# `netd_k`.
SCENARIOS = {
    # --- NUC -----------------------------------------------------------------------------------
    "nuc-office-orbit": dict(
        issue_figure="1.03 m",
        brief="office orbit; NUC every 2.5 s frozen 0.4 s, strong column/pixel FPN, 0.1 K/√s walk, 70 mK",
        issue="issue 14's first failure (1.03 m under the default config)",
        what="The quickstart's office orbit (medium) with a shutter correction every 2.5 s that freezes the "
             "output for 0.4 s, strong column/pixel FPN (90 and 48 counts/K, stress/fpn.toml's upper points) "
             "drifting with a fast focal-plane random walk (0.1 K/√s, 10× the default) and 70 mK NETD. The frozen "
             "frames repeat the last image while the camera keeps moving (about 0.3 m and 7° per freeze), so tracking "
             "must resume from a stale pose and across the offset reset of each correction.",
        scene='file = "builtin:office"', speed="medium", base=ORBIT, handheld=HANDHELD_ORBIT, duration_s=6.5,
        fpn=STRONG_COLUMN_PIXEL_FPN, sensor={"random_walk_k_per_sqrt_s": 0.1},
        nuc={"enabled": True, "interval_s": 2.5, "drift_threshold_k": 0.0, "freeze_s": 0.4}, netd_k=0.07),
    "nuc-desk-xyz-slow": dict(
        brief="desk xyz; NUC every 2.5 s frozen 0.4 s, nothing else changed",
        what="Table I's desk-xyz-slow with only the shutter corrections of nuc-office-orbit (every 2.5 s, 0.4 s "
             "frozen) and otherwise default sensor settings: isolates the freeze and the offset reset from the "
             "noise and FPN of that scenario.",
        scene='file = "builtin:office"', speed="slow", base=DESK_XYZ, handheld=HANDHELD, duration_s=6.5,
        nuc={"enabled": True, "interval_s": 2.5, "drift_threshold_k": 0.0, "freeze_s": 0.4}),
    "nuc-halfsphere-fast": dict(
        brief="desk half-sphere; NUC every 2 s frozen 0.5 s",
        what="Table I's desk-halfsphere-fast with a shutter correction every 2 s frozen for 0.5 s (the Lepton "
             "default freeze): at the fast half-sphere's rates (up to 1.0 rad/s) the camera turns by up to about 30° during a "
             "freeze.",
        scene='file = "builtin:office"', speed="fast", base=HALF_SPHERE, handheld=HANDHELD, duration_s=6.5,
        nuc={"enabled": True, "interval_s": 2.0, "drift_threshold_k": 0.0, "freeze_s": 0.5}),
    # --- FPN and sensor drift ------------------------------------------------------------------
    "fpn-drift-orbit": dict(
        brief="office orbit; strong column/pixel FPN on a 0.1 K/√s walk, no NUC",
        what="nuc-office-orbit without the corrections and at 40 mK: the office orbit (medium) with strong "
             "column/pixel FPN (90 and 48 counts/K) on a fast focal-plane random walk (0.1 K/√s), never "
             "corrected. Separates the FPN cause of issue 14's first failure from the freezes.",
        scene='file = "builtin:office"', speed="medium", base=ORBIT, handheld=HANDHELD_ORBIT, duration_s=4.0,
        fpn=STRONG_COLUMN_PIXEL_FPN, sensor={"random_walk_k_per_sqrt_s": 0.1}, nuc=NUC_OFF),
    "fpn-drift-desk-xyz-slow": dict(
        brief="desk xyz; strong column/pixel FPN on a 0.2 K/√s walk, no NUC",
        what="Table I's desk-xyz-slow with strong column/pixel FPN (90 and 48 counts/K) on a focal-plane random "
             "walk of 0.2 K/√s (20× the default; about 0.4 K over the 4 s), never corrected: static stripes and "
             "pixel offsets that grow and change during the sequence pull the edges and the photometric "
             "residual towards the image grid.",
        scene='file = "builtin:office"', speed="slow", base=DESK_XYZ, handheld=HANDHELD, duration_s=4.0,
        fpn=STRONG_COLUMN_PIXEL_FPN, sensor={"random_walk_k_per_sqrt_s": 0.2}, nuc=NUC_OFF),
    "fpn-warmup-halfsphere-slow": dict(
        brief="desk half-sphere; strong FPN while warming 1.5 K after power-on, no NUC",
        what="Table I's desk-halfsphere-slow just after power-on: thermal-inertial's strong FPN (every term "
             "about twice the default) while the focal plane warms by 8 K with τ 20 s (about 1.5 K over the 4 s) "
             "plus a 0.05 K/√s walk, never corrected: a global offset ramp of several kelvin equivalent and "
             "column stripes growing to over 1 K.",
        scene='file = "builtin:office"', speed="slow", base=HALF_SPHERE, handheld=HANDHELD, duration_s=4.0,
        fpn=STRONG_FPN, sensor=WARMUP_SENSOR, nuc=NUC_OFF),
    # Added 2026-12-23 as a pair that sorts after fpn-warmup-halfsphere-slow, so the rule deals one to
    # each half and every earlier assignment stays as it was: the corrected sensor made the warm-up
    # the FPN class's hardest case, and the tune half had no warm-up scenario to decide a default on.
    "fpn-warmup-orbit": dict(
        brief="office orbit; strong FPN while warming 1.5 K after power-on, no NUC",
        what="The office orbit (medium) of fpn-drift-orbit just after power-on, with the warm-up of "
             "fpn-warmup-halfsphere-slow: thermal-inertial's strong FPN (every term about twice the default) while "
             "the focal plane warms by 8 K with τ 20 s plus a 0.05 K/√s walk, never corrected.",
        scene='file = "builtin:office"', speed="medium", base=ORBIT, handheld=HANDHELD_ORBIT, duration_s=4.0,
        fpn=STRONG_FPN, sensor=WARMUP_SENSOR, nuc=NUC_OFF),
    "fpn-warmup-xyz-slow": dict(
        brief="desk xyz; strong FPN while warming 1.5 K after power-on, no NUC",
        what="Table I's desk-xyz-slow with the warm-up of fpn-warmup-halfsphere-slow: thermal-inertial's strong "
             "FPN while the focal plane warms by 8 K with τ 20 s plus a 0.05 K/√s walk, never corrected.",
        scene='file = "builtin:office"', speed="slow", base=DESK_XYZ, handheld=HANDHELD, duration_s=4.0,
        fpn=STRONG_FPN, sensor=WARMUP_SENSOR, nuc=NUC_OFF),
    # --- outdoor courtyard --------------------------------------------------------------------
    "courtyard-facade-walk": dict(
        issue_figure="6.3 cm",
        brief="walk facing the sunlit facade 5 m away (planar, smooth gradients, windows)",
        issue="issue 14's second failure (6.3 cm)",
        what="An outdoor walk (medium, 1.3 m/s, with the gait of the thermal-inertial walks) along the sunlit "
             "facade of the built-in courtyard, 5 m from it and facing it: a planar wall with smooth "
             "temperature gradients, sky-mirroring windows and a door, a strip of the warm paving at the "
             "bottom of the view. The depth is one plane at 5 m (σ ≈ 5 cm) that leaves the motion along it unconstrained.",
        scene='file = "builtin:courtyard"', speed="medium", handheld=GAIT, duration_s=4.0,
        base=walk([-0.6, SUNLIT_FACADE_Y - 5.0, 1.5], [1.0, 0.0, 0.0], [0.0, 5.0, 0.0], 1.3, WALK_BASE_S)),
    "courtyard-oblique-facade-walk": dict(
        brief="the same walk looking 45° ahead: facade beyond the depth range, sky",
        what="The walk of courtyard-facade-walk (medium, 5 m from the sunlit facade) looking 45° ahead along "
             "the facade instead of at it: the wall recedes from 5 m to beyond the 8 m depth range, so about "
             "a third of the view has no depth, and past the facade's east end the cold sky comes into view.",
        scene='file = "builtin:courtyard"', speed="medium", handheld=GAIT, duration_s=4.0,
        base=walk([-0.6, SUNLIT_FACADE_Y - 5.0, 1.5], [1.0, 0.0, 0.0], [5.0, 5.0, -0.1], 1.3, WALK_BASE_S)),
    "courtyard-shaded-facade-walk-slow": dict(
        brief="walk facing the shaded facade 5 m away (0.5 K of broad noise)",
        what="A slow walk (0.65 m/s, gait scaled with it) along the shaded facade of the courtyard, 5 m from it "
             "and facing it: a wall at air temperature whose only texture is 0.5 K of broad noise (2 m "
             "scale), so almost everything in view is one depth plane of low contrast.",
        scene='file = "builtin:courtyard"', speed="slow", handheld=GAIT, duration_s=4.0,
        base=walk([SHADED_FACADE_X + 5.0, -5.5, 1.5], [0.0, 1.0, 0.0], [-5.0, 0.0, 0.0], 1.3, WALK_BASE_S)),
    # --- procedural rooms ----------------------------------------------------------------------
    **{f"room-seed-{k}-slow": dict(
        issue_figure="4.1 cm / 1.3 cm (seeds not given)",
        brief=f"procedural room, seed {k} (two desks, a person), looking at the window wall",
        issue="issue 14's procedural rooms seen from 1.2 m (there 4.1 cm with 11 lost frames, and 1.3 cm); the "
              "issue gives no seeds, so this is one of four",
        what=f"A procedural room (`procedural_room.seed = {k}`: random size 5–9 × 4–8 m, gradient walls, a cold "
             "window over a hot radiator, two desks with warm monitors, a person, a pipe, a shelf) seen from "
             "1.2 m height: Table I's xyz shake (slow) around a point 1 m south of the room's centre, looking "
             "north towards the window wall. The layout is drawn from the scenario seed and this one, so every "
             "trial seed is another room; this seed is one of the first four that keep the camera at least 0.3 m "
             "from every surface for trial seeds 11 and 12.",
        scene=f"[scene.procedural_room]\nseed = {k}", speed="slow", handheld=HANDHELD, duration_s=4.0,
        base=xyz_shake([0.0, -1.0, 1.2], [0.0, 2.0, 0.9], [0.12, 0.04, 0.06])) for k in ROOM_SEEDS},
    # --- near-textureless views ----------------------------------------------------------------
    "textureless-room-blank-slow": dict(
        issue_figure="12.0 cm",
        brief="empty procedural room (seed 5): blank south wall and floor",
        issue="issue 14's nearly textureless procedural room (12.0 cm)",
        what="An empty procedural room (`procedural_room.seed = 5`, no desks, no people) seen from 1.2 m height, "
             "looking south and down at the blank south wall and the floor: a vertical temperature ramp of "
             "under 0.7 K/m, 0.2–0.6 K of smooth floor noise and the wall–floor edge are all there is. The "
             "shake's largest axis (x, 12 cm) runs along the wall.",
        scene="[scene.procedural_room]\nseed = 5\ndesks = 0\npeople = 0", speed="slow", handheld=HANDHELD,
        duration_s=4.0, base=xyz_shake([0.0, 0.5, 1.2], [0.0, -2.0, 0.3], [0.12, 0.04, 0.06])),
    "textureless-office-wall-slow": dict(
        brief="office: blank east wall and floor from 1.5 m",
        what="The built-in office's blank east wall and the floor in front of it, seen from 1.5 m at 1.2 m "
             "height, looking down 34°: a 0.6 K/m vertical ramp on the wall, 0.35 K of smooth floor noise and "
             "the wall–floor edge. The shake's largest axis (y, 12 cm) runs along the wall.",
        scene='file = "builtin:office"', speed="slow", handheld=HANDHELD, duration_s=4.0,
        base=xyz_shake([2.5, -0.8, 1.2], [4.0, -0.8, 0.2], [0.04, 0.12, 0.06])),
    # --- 640×512 -------------------------------------------------------------------------------
    "hires-640x512-60hz-desk-xyz-slow": dict(
        issue_figure="1.8 cm, 0.59 FPS",
        brief="desk xyz at 640×512, 60 Hz",
        issue="issue 14's 640×512 at 60 Hz (1.8 cm, but at 0.59 FPS)",
        what="Table I's desk-xyz-slow at 640×512 and 60 Hz (the readout 512 × 27.8 µs = 14.2 ms fits the "
             "16.7 ms frame): eight times the pixels per second of the suite. The only scenario of this size.",
        scene='file = "builtin:office"', speed="slow", base=DESK_XYZ, handheld=HANDHELD, duration_s=4.0,
        size=(640, 512), rate_hz=60.0),
    # --- NETD ----------------------------------------------------------------------------------
    "netd-100mk-halfsphere-slow": dict(
        brief="desk half-sphere at 100 mK NETD",
        what="Table I's desk-halfsphere-slow at 100 mK NETD (2.5× the suite's 40 mK): noisier edges and "
             "photometric residuals on the office's 1–2 K contrasts.",
        scene='file = "builtin:office"', speed="slow", base=HALF_SPHERE, handheld=HANDHELD, duration_s=4.0,
        netd_k=0.10),
    "netd-70mk-dark-xyz-slow": dict(
        brief="dark desk xyz (contrasts < 1 K) at 70 mK NETD",
        what="Table I's dark-xyz-slow (the office with contrasts scaled by 0.08, most under 1 K) at 70 mK NETD: "
             "the signal-to-noise ratio of the dark scene drops by almost half.",
        scene='file = "../../../scenes/office-dark.toml"', speed="slow", base=DESK_XYZ, handheld=HANDHELD,
        duration_s=4.0, netd_k=0.07),
    # --- faster motion -------------------------------------------------------------------------
    "fast-3x-desk-xyz": dict(
        brief="desk xyz at 3× time",
        what="Table I's desk xyz shake at 3× time (Table I's fast is 2×): up to 0.8 m/s and 0.74 rad/s with the "
             "handheld shake, which speeds up with it, and the τ blur growing accordingly.",
        scene='file = "builtin:office"', speed=3.0, base=DESK_XYZ, handheld=HANDHELD, duration_s=4.0),
    "fast-4x-halfsphere": dict(
        brief="desk half-sphere at 4× time",
        what="Table I's half-sphere at 4× time: a revolution of the desk every 5 s, up to 2.0 rad/s and 2.8 m/s "
             "with the handheld shake, twice the rates of desk-halfsphere-fast.",
        scene='file = "builtin:office"', speed=4.0, base=HALF_SPHERE, handheld=HANDHELD, duration_s=4.0),
}


def speed_text(speed):
    return f'"{speed}"' if isinstance(speed, str) else f"{speed:.1f}"


def is_slow(speed):
    return speed == "slow"


def table(name, values):
    out = [f"[{name}]"]
    for key, value in values.items():
        out.append(f"{key} = {str(value).lower() if isinstance(value, bool) else value}")
    return "\n".join(out)


def comment(text):
    return ["# " + line for line in textwrap.wrap(text, width=98, break_on_hyphens=False, break_long_words=False)]


def split():
    """(file name, half) in the rule's order: class by class, by name, alternating from tune."""
    ordered = sorted(SCENARIOS, key=lambda name: (list(CLASSES).index(name.split("-")[0]), name))
    return [(name, HALVES[k % 2]) for k, name in enumerate(ordered)]


def scenario_file(name, half):
    s = SCENARIOS[name]
    cls = name.split("-")[0]
    width, height = s.get("size", (320, 256))
    success = 0.02 if is_slow(s["speed"]) else 0.04
    header = comment(f"Thermal-depth wide, {cls} class — {CLASSES[cls]}. {s['what']}")
    if s.get("issue"):
        header += comment(f"Reproduces {s['issue']}.")
    header += [f"# Half: {half} (scenarios/thermal-depth-wide/README.md gives the rule; tune only on tune/).",
               f"# Generated by {GENERATOR}; do not edit by hand.",
               f"# Pass: ATE RMSE under SE(3) alignment <= {success} m ({'slow' if success == 0.02 else 'not slow'}; "
               "acceptable <= 0.10 m), every frame tracked."]
    translation, rotation, bandwidth, components = s["handheld"]
    handheld = ["[trajectory.handheld]", f"translation_rms_m = {translation}", f"rotation_rms_deg = {rotation}",
                f"bandwidth_hz = {bandwidth}"] + ([f"components = {components}"] if components else [])
    camera = ["[camera]", f"rate_hz = {s.get('rate_hz', 30.0)}", f"width = {width}", f"height = {height}",
              "hfov_deg = 50.0", "", "[camera.microbolometer]", "tau_s = 0.008", "line_time_s = 27.8e-6"]
    for key, title in (("fpn", "camera.fpn"), ("sensor", "camera.sensor_temperature"), ("nuc", "camera.nuc")):
        if key in s:
            camera += ["", table(title, s[key])]
    camera += ["", "[camera.noise]", f"netd_k = {s.get('netd_k', 0.04)}"]
    body = [f'name = "wide-{name}"', "seed = 11", f"duration_s = {s['duration_s']}", "", "[scene]", s["scene"], "",
            "[trajectory]", f"speed = {speed_text(s['speed'])}", "", s["base"], ""] + handheld + [""] + camera + [
        "", "[depth]", "enabled = true", "", "[imu]", "rate_hz = 200.0", "",
        "[slam]", 'system = "pi-eat"', "time_limit_s = 1800.0", "",
        "[evaluation]", 'alignment = "se3"', 'render_reference = "pi-eat-preprocessed"', "",
        "[criteria]", f"ate_rmse_m = {{ success = {success}, acceptable = 0.10 }}", "coverage_min = 1.0"]
    return "\n".join(header + body) + "\n"


def readme(assignment):
    rows = []
    for name, half in assignment:
        s = SCENARIOS[name]
        cls = name.split("-")[0]
        speed = s["speed"] if isinstance(s["speed"], str) else f"{s['speed']:g}×"
        success = "2 cm" if is_slow(s["speed"]) else "4 cm"
        rows.append(f"| `{half}/{name}.toml` | {cls} | {half} | {speed}, {s['duration_s']:g} s | {success} | "
                    f"{s.get('issue_figure', '')} | {s['brief']} |")
    classes = "\n".join(f"| `{cls}` | {text} |" for cls, text in CLASSES.items())
    return f"""# `thermal-depth-wide/`: PI-EAT-SLAM's generalisation suite (issue 14, item 1)

Generated by `{GENERATOR}`; do not edit by hand (edit the
script and run it from the repository root).

PI-EAT-SLAM was tuned on the eight Table I scenarios of `../thermal-depth/`, which all pass. These
{len(assignment)} scenarios use settings those never do, the ones issue 14 reports included (its
figures under the default configuration are in the table below). The issue gives no seeds, FPN
amplitudes or trajectories for those, so these are the script's choices; each file's header
comment states them, what the scenario stresses and why.

Everything else follows `../thermal-depth/`: seed 11, 4 s (6.5 s for the NUC class, so that two
corrections fall inside it), 320×256 at 30 Hz (the one 640×512 scenario at 60 Hz), τ 8 ms,
27.8 µs/row, depth on, a 200 Hz IMU, `[slam] system = "pi-eat"` with its default configuration,
SE(3) alignment, renders scored against the PI-EAT-preprocessed radiance. Criteria (issue 14's
acceptance): ATE RMSE ≤ 2 cm for slow scenarios and ≤ 4 cm for the others passes, up to 10 cm is
ACCEPTABLE, and every (non-frozen) frame must be tracked.

## Classes

A scenario's class is the first word of its file name.

| class | stresses |
|---|---|
{classes}

## The split: `tune/` and `held-out/`

The suite was split **before any SLAM change**, by a fixed rule that does not look at results
or at how hard a scenario looks: list the scenarios class by class in the order of the table
above, by file name within a class, and deal them alternately to `tune/` and `held-out/`,
starting with `tune/`. Consecutive members of a class land in different halves, so every class
with two or more scenarios is in both halves (the 640×512 class has one), and the halves differ
in size by at most one. `tests/scenarios_valid.rs` checks that the folders follow the rule.

**Tuning may only look at `tune/`**: run, read and change the system against those scenarios
alone. `held-out/` is run only to report how the tuned system generalises; a change made because
of a held-out result makes that half a tuning set, and it then needs new held-out scenarios.

```sh
isotherm run scenarios/thermal-depth-wide/tune/       # the tuning half
isotherm run scenarios/thermal-depth-wide/held-out/   # the held-out half (reporting only)
isotherm run scenarios/thermal-depth-wide/            # both (folders are searched recursively)
```

| file | class | half | speed, duration | pass | issue 14 (default config) | stresses |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}

The procedural rooms are drawn from the scenario seed and `procedural_room.seed` together, so
with `--seeds N` every trial seed is another room on the same camera path. The room class uses
`procedural_room.seed` {", ".join(map(str, ROOM_SEEDS[:-1]))} and {ROOM_SEEDS[-1]}, the first four whose rooms keep the camera at
least 0.3 m from every surface for trial seeds 11 and 12 (seeds 1, 2, 4 and 5 bring it closer);
no SLAM ran on any of them. `tests/scenarios_valid.rs` checks that clearance for every scenario
at seeds 11 and 12: `--seeds 2` is safe, more seeds may put a room's camera inside an object.
"""


def main():
    root = Path(__file__).resolve().parents[1] / "scenarios/thermal-depth-wide"
    assignment = split()
    for half in HALVES:
        folder = root / half
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.toml"):  # drop files of renamed or moved scenarios
            if f"Generated by {GENERATOR}" in old.read_text():
                old.unlink()
    for name, half in assignment:
        (root / half / f"{name}.toml").write_text(scenario_file(name, half))
    (root / "README.md").write_text(readme(assignment))


if __name__ == "__main__":
    main()
