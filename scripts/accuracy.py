#!/usr/bin/env python3
"""Plot what accuracy costs: |relative error of <sxy_e>| versus wall seconds per unit strain.

Usage: scripts/accuracy.py DIR   (DIR holds accuracy.parquet from `durian accuracy`)

One marker per variant (integrator-solver), labelled with its time step; error bars are the
combined statistical error of the difference; open markers are differences below the noise
(< 2 sigma). The Pareto front (no other run is both cheaper and more accurate) is drawn as a
line. The reference has zero error by definition and is drawn at the bottom edge; refused and
diverged runs are listed in the title, not plotted. Writes DIR/accuracy.png.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402


def pareto(points):
    """Indices of points (cost, err) not dominated by a cheaper-and-at-least-as-accurate one."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def main(argv):
    if len(argv) != 2:
        sys.exit(__doc__)
    d = Path(argv[1])
    table = pq.read_table(d / "accuracy.parquet")
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    rows = table.to_pylist()
    ran = [r for r in rows if r["measured"] and not r["reference"]]
    ref = next(r for r in rows if r["reference"])
    skipped = {}
    for r in rows:
        if not r["measured"]:
            skipped.setdefault(r["status"], []).append(f'{r["variant"]}@{r["dt"]:g}')

    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    # Only the reference is exactly zero; it sits below the smallest nonzero error.
    nonzero = [abs(r["sxy_e_rel"]) for r in ran if r["sxy_e_rel"] != 0] or [1e-3]
    floor = min(nonzero) / 3
    errs = {id(r): max(abs(r["sxy_e_rel"]), floor) for r in ran}
    markers = "osD^v<>ph*"
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    variants = list(dict.fromkeys(r["variant"] for r in ran))
    for k, v in enumerate(variants):
        rs = sorted((r for r in ran if r["variant"] == v), key=lambda r: r["dt"])
        c, m = colors[k % len(colors)], markers[k % len(markers)]
        x = [r["wall_per_strain"] for r in rs]
        y = [errs[id(r)] for r in rs]
        e = [r["sxy_e_rel_err"] for r in rs]
        ax.errorbar(x, y, yerr=e, fmt="none", ecolor=c, capsize=2, alpha=0.35, lw=1)
        ax.plot(x, y, "-", color=c, lw=0.6, alpha=0.5)
        for r, xi, yi in zip(rs, x, y):
            ax.plot([xi], [yi], m, ms=6, color=c, mec=c,
                    mfc="white" if r["sxy_e_below_noise"] else c)
            ax.annotate(f'{r["dt"]:g}', (xi, yi), textcoords="offset points", xytext=(4, 3),
                        fontsize=7, color=c)
        ax.plot([], [], m, color=c, label=v)
    ax.plot([ref["wall_per_strain"]], [floor], "k*", ms=11,
            label=f'reference (euler-direct dt={ref["dt"]:g}), error 0')
    pts = [(r["wall_per_strain"], errs[id(r)]) for r in ran]
    front = pareto(pts)
    if front:
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1,
                label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall seconds per unit strain (one core)")
    ax.set_ylabel(r"$|\langle\sigma^e_{xy}\rangle - \mathrm{ref}| / |\mathrm{ref}|$")
    title = (f'N={meta.get("durian.accuracy.n", "?")}, window {meta.get("durian.accuracy.window", "?")} strain; '
             "open = below noise (< 2σ)")
    if skipped:
        title += "\nnot plotted: " + "; ".join(
            f"{len(v)} {k}" + (f" ({', '.join(v)})" if len(v) <= 3 else "") for k, v in skipped.items())
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    fig.savefig(d / "accuracy.png", dpi=120)
    print(d / "accuracy.png")


if __name__ == "__main__":
    main(sys.argv)
