#!/usr/bin/env python3
"""Wall time per unit strain against the shear rate, for every variant of `durian accuracy`.

Usage: scripts/rate_cost.py OUT.png DIR [DIR ...]

Each DIR holds accuracy.parquet of one physical point (phi, shear rate). For each density, one
line per variant (forward Euler, rkc at each tolerance): the wall seconds per unit strain
(median over the folders of the same point), with the relative difference of <sxy_e> from
forward Euler written beside the rkc points. Forward Euler at its bound costs ~1/gd per strain;
an integrator whose step follows the dynamics flattens that line. Prints the table it draws.
"""

import json
import re
import statistics
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

COLOURS = ["#332288", "#88ccee", "#44aa99", "#117733", "#999933", "#cc6677", "#aa4499"]
INTEGRATORS = {"euler": "forward Euler", "implicit": "linearly implicit Euler", "rkc": "rkc",
               "adaptive_implicit": "adaptive implicit"}


def readable(variant):
    """'rkc0.1-direct' -> 'rkc, dt_tol = 0.1'; 'euler-cg1e-6' -> 'forward Euler, CG 1e-6'."""
    m = re.fullmatch(r"(?P<integ>[a-z_]+?)(?P<tol>[0-9][0-9.e+-]*)?-(?P<solv>direct|cg[0-9.e+-]+)",
                     variant)
    if not m:
        return variant
    text = INTEGRATORS.get(m["integ"], m["integ"])
    if m["tol"]:
        text += f", dt_tol = {m['tol']}"
    if m["solv"] != "direct":
        text += f", CG tol {m['solv'][2:]}"
    return text


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, dirs = sys.argv[1], sys.argv[2:]
    cost = defaultdict(list)  # (phi, variant) -> [(rate, wall/strain, rel, rel_err)]
    sizes = defaultdict(set)  # phi -> N of its folders
    for d in dirs:
        t = pq.read_table(f"{d}/accuracy.parquet")
        meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
        scene = json.loads(meta["durian.scene"])
        n = meta.get("durian.accuracy.n") or scene.get("n")
        if n is not None:
            sizes[scene["phi"]].add(int(n))
        for r in t.to_pylist():
            if not r["measured"]:
                continue
            cost[(scene["phi"], r["variant"])].append(
                (scene["shear_rate"], r["wall_per_strain"], r["sxy_e_rel"], r["sxy_e_rel_err"])
            )
    phis = sorted({p for p, _ in cost})
    variants = sorted({v for _, v in cost}, key=lambda v: (not v.startswith("euler"), v))
    fig, axes = plt.subplots(1, len(phis), figsize=(4.2 * len(phis), 4), sharey=True,
                             squeeze=False)
    print(f"{'phi':>7} {'variant':>18} {'rate':>8} {'s/strain':>10} {'rel sxy_e':>16}")
    for ax, phi in zip(axes[0], phis):
        for c, v in zip(COLOURS, variants):
            pts = defaultdict(list)
            for rate, w, rel, err in cost.get((phi, v), []):
                pts[rate].append((w, rel, err))
            if not pts:
                continue
            rates = sorted(pts)
            walls = [statistics.median(p[0] for p in pts[r]) for r in rates]
            ax.plot(rates, walls, marker="o", color=c, label=readable(v),
                    ls="--" if v.startswith("euler") else "-")
            for r, w in zip(rates, walls):
                rel, err = pts[r][0][1], pts[r][0][2]
                print(f"{phi:>7} {v:>18} {r:>8.0e} {w:>10.3g} {100 * rel:>+7.2f}±{100 * err:.2f} %")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("shear rate γ̇  (k/b)")
        ns = sorted(sizes.get(phi, ()))
        size = "" if not ns else f", N = {ns[0]}" if len(ns) == 1 else f", N = {ns[0]}–{ns[-1]}"
        ax.set_title(f"φ = {phi}{size}", fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
    axes[0][0].set_ylabel("wall time per unit strain  (s, one core)")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    print(f"-> {out}")


if __name__ == "__main__":
    main()
