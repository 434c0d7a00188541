#!/usr/bin/env python3
"""Wall time per unit strain of a sweep's finished jobs against the shear rate, by integrator.

Usage: scripts/sweep_cost.py OUT.png RESULTS_DIR [RESULTS_DIR ...] [--point "LABEL=RATE,S"]...

Reads every finished job's scene.json and summary.json (wall seconds of the stepping loop,
strain reached) under RESULTS_DIR/jobs/ and draws, per density, the seconds per unit strain of
each integrator against the shear rate: forward Euler at its bound costs ~1/gd per strain, an
integrator whose step follows the dynamics flattens the line. These are whole 20-strain jobs
(transient included) as the sweep ran them, so they carry the machine's load at the time
(normally one job per core); the table printed gives the numbers drawn and N. `--point` adds a
measurement made elsewhere (e.g. forward Euler where the sweep ran rkc), drawn hollow.
"""

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from figstyle import colours, log_log  # noqa: E402


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    args = sys.argv[2:]
    points = [args[i + 1] for i, a in enumerate(args) if a == "--point"]
    dirs = [Path(a) for i, a in enumerate(args) if a != "--point" and (i == 0 or args[i - 1] != "--point")]
    out = Path(sys.argv[1])
    cost = defaultdict(list)  # (phi, integrator) -> [(rate, s per strain, n)]
    for d in dirs:
        for job in sorted((d / "jobs").glob("*")):
            try:
                scene = json.loads((job / "scene.json").read_text())
                summary = json.loads((job / "summary.json").read_text())
                status = json.loads((job / "status.json").read_text())
            except (OSError, ValueError):
                continue
            if status.get("state") != "done" or summary.get("strain", 0) <= 0:
                continue
            key = (scene["phi"], scene["integrator"])
            cost[key].append((scene["shear_rate"], summary["wall_seconds"] / summary["strain"],
                              scene["n"]))
    if not cost:
        sys.exit("no finished job found")
    phis = sorted({p for p, _ in cost})
    integrators = sorted({i for _, i in cost})
    style = dict(zip(integrators, ["o-", "s--", "^:", "d-."]))
    col = dict(zip(phis, colours(len(phis))))
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    print("phi  integrator  rate  s/strain (median over seeds)  N")
    for (phi, integ), pts in sorted(cost.items()):
        by_rate = defaultdict(list)
        for rate, c, n in pts:
            by_rate[rate].append((c, n))
        rates = sorted(by_rate)
        ys = [statistics.median(c for c, _ in by_rate[r]) for r in rates]
        for r, y in zip(rates, ys):
            print(f"{phi}  {integ}  {r:g}  {y:.4g}  {by_rate[r][0][1]}")
        ax.plot(rates, ys, style[integ], color=col[phi], label=f"φ = {phi}, {integ}", ms=4)
    for k, pt in enumerate(points):
        label, xy = pt.rsplit("=", 1)
        x, y = (float(v) for v in xy.split(","))
        ax.plot([x], [y], "D", mfc="none", color="#000000" if k == 0 else "#777777", ms=7,
                label=label)
        print(f"point  {label}  {x:g}  {y:.4g}")
    log_log(ax)
    ax.set_xlabel(r"shear rate $\dot\gamma$ ($k/b$)")
    ax.set_ylabel("wall time per unit strain (s)")
    names = ", ".join(d.name for d in dirs)
    ax.set_title(f"finished jobs of {names}: whole 20-strain runs", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=140)
    print(out)


if __name__ == "__main__":
    main()
