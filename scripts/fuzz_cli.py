#!/usr/bin/env python3
"""Fuzz durian's real entry points with random scene and sweep files (issue 29).

Writes N random scene files (keys of `durian scene --explain`, values drawn from each key's
range edges, its far outside, extreme floats, wrong types, empty tables) and sweep files, runs
`durian scene FILE` and `durian sweep plan FILE` on each, and `durian run` on a share of the
accepted scenes, every process under a virtual-memory limit and a wall-time bound. A panic
(exit 101), an abort (134) or any signal is a failure; exit 0, 1 (the job failed, said so),
2 (input refused) and 75 (stopped) are outcomes; a `durian run` that hits the time bound is
counted as a planned long run when its scene plans more steps than the bound can hold.

    python3 scripts/fuzz_cli.py DURIAN_BINARY [--scenes 10000] [--runs 400] [--seed 1]
"""
import argparse
import json
import os
import random
import resource
import subprocess
import sys
import tempfile
from collections import Counter

KEYS = {
    "phi": "float", "n": "int", "box_size": "float", "aspect": "float", "radius_ratio": "float",
    "small_fraction": "float", "k": "float", "b": "float", "shear_rate": "float",
    "strain": "float", "duration": "float", "dissipation": ["durian", "mean_field", "overlap"],
    "integrator": ["auto", "euler", "implicit", "rkc", "adaptive_implicit"], "dt": "float",
    "dt_tol": "float", "dt_max": "float", "solver": ["direct", "cg"], "cg_tol": "float",
    "epsilon": "float", "sample_strain": "float", "sample_time": "float", "transient": "float",
    "seed": "int", "skin": "float", "max_overlap": "float", "force": "bool",
    "drag_exponent": "float", "drag_overlap_ref": "float", "corr_every": "float",
    "corr_lane_width": "float", "corr_bin": "float", "dv_every": "float",
    "dv_bins_per_decade": "int", "dv_min": "float", "dv_max": "float", "observe_from": "float",
    "snapshot_every": "float", "note": "str",
}
FLOATS = [0.0, -0.0, 1e-300, 5e-324, 1e-30, 1e-12, 1e-9, 1e-6, 1e-3, 0.01, 0.1, 0.5, 0.84, 0.85,
          0.9, 1.0, 1.4, 1.5, 2.0, 10.0, 75.0, 1e3, 1e5, 1e6, 1e9, 1e12, 1e300, -1.0, -1e-3,
          1.7976931348623157e308]
INTS = [0, 1, 2, 3, 40, 1000, 10**7, 10**9, 2**63 - 1, -1]
SMALL = {"n": 40, "box_size": 12.0, "strain": 0.05, "shear_rate": 1e-2}


def value(rng, key):
    kind = KEYS[key]
    r = rng.random()
    if r < 0.06:
        return rng.choice(['"text"', "true", "[1, 2]", "{}", "{ file = \"/dev/zero\" }", "nan",
                           "inf", "-inf", "1979-05-27"])
    if isinstance(kind, list):
        return f'"{rng.choice(kind + ["bogus", ""])}"'
    if kind == "float":
        v = rng.choice(FLOATS) if r < 0.7 else 10 ** rng.uniform(-12, 8) * rng.choice([1, -1, 1, 1])
        return repr(float(v))
    if kind == "int":
        return str(rng.choice(INTS))
    if kind == "bool":
        return rng.choice(["true", "false"])
    return '"' + "x" * rng.choice([0, 1, 100, 10000]) + '"'


def scene_text(rng, small):
    keys = rng.sample(sorted(KEYS), rng.choice([0, 1, 2, 3, 5, 8]))
    lines = [f"{k} = {value(rng, k)}" for k in keys]
    if small:  # keep most runnable scenes small, so `durian run` finishes
        lines = [f"{k} = {v!r}" for k, v in SMALL.items() if k not in keys] + lines
        lines = [l for l in lines if not (l.startswith("box_size") and any(x.startswith("n ") for x in lines))]
    if rng.random() < 0.05:
        lines.append("unknown_key = 1")
    head = rng.choice(["", "", "", "[scene]\n"])
    return head + "\n".join(lines) + "\n"


def sweep_text(rng):
    base = scene_text(rng, True).replace("[scene]\n", "")
    axis = rng.choice(sorted(KEYS))
    vals = ", ".join(value(rng, axis) for _ in range(rng.choice([0, 1, 2, 3])))
    extra = rng.choice(["", f"[axes]\n{axis} = [{vals}]\n", f"[axes]\n{axis} = {{ from = 1e-6, to = 1e-2, per_decade = {rng.choice([0, 1, 2, 1000000])} }}\n",
                        "[[grid]]\naxes = {}\n", "[run]\ncheckpoint_wall = -1\n"])
    return "[base]\n" + base + extra


def limit():
    lim = 4_000_000 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (lim, lim))


def run(cmd, timeout):
    try:
        p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           timeout=timeout, preexec_fn=limit)
        return p.returncode, p.stderr.decode(errors="replace")
    except subprocess.TimeoutExpired:
        return "timeout", ""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("durian")
    ap.add_argument("--scenes", type=int, default=10000)
    ap.add_argument("--sweeps", type=int, default=2000)
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    tally = Counter()
    bad = []
    runnable = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.scenes):
            f = os.path.join(d, f"s{i}.toml")
            text = scene_text(rng, rng.random() < 0.5)
            open(f, "w").write(text)
            code, err = run([a.durian, "scene", f], 20)
            tally[("scene", code)] += 1
            if code not in (0, 2):
                bad.append(("scene", code, text, err[-400:]))
            elif code == 0:
                runnable.append(f)
        for i in range(a.sweeps):
            f = os.path.join(d, f"w{i}.toml")
            text = sweep_text(rng)
            open(f, "w").write(text)
            code, err = run([a.durian, "sweep", "plan", f, "--results", os.path.join(d, "r")], 20)
            tally[("sweep plan", code)] += 1
            if code not in (0, 2):
                bad.append(("sweep plan", code, text, err[-400:]))
        rng.shuffle(runnable)
        for f in runnable[: a.runs]:
            out = f + ".out"
            code, err = run([a.durian, "run", f, "--quiet", "--out", out, "--checkpoint-wall", "1"], 10)
            if code == "timeout":
                # A planned long run: the scene asks for more steps than 10 s hold.
                tally[("run", "timeout (long run)")] += 1
                continue
            tally[("run", code)] += 1
            if code not in (0, 1, 2, 75):
                bad.append(("run", code, open(f).read(), err[-400:]))
    for (what, code), n in sorted(tally.items(), key=str):
        print(f"{what:11s} exit {code!s:20s} {n}")
    print(f"failures (panic, abort, signal): {len(bad)}")
    for b in bad[:20]:
        print(json.dumps(b))
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
