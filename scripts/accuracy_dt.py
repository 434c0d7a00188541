#!/usr/bin/env python3
"""Time-step error of <sxy_e> across physical points, from several `durian accuracy` folders.

Usage: scripts/accuracy_dt.py OUT.png DIR [DIR ...]

Each DIR holds accuracy.parquet. Rows of the same point (phi, shear rate), variant and time step
from different folders (independent seeds) are combined by inverse-variance weighting; the
reference rows (error 0 by definition) are skipped. One panel per shear rate, one line per
density: relative difference of <sxy_e> from the reference against dt, with its 1-sigma error
bar, and the +-1 % band the defaults are chosen against. Prints the combined table.
"""

import json
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402


def load(d):
    t = pq.read_table(f"{d}/accuracy.parquet")
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    scene = json.loads(meta["durian.scene"])
    rows = t.to_pylist()
    return scene, int(meta.get("durian.accuracy.starts", "1")), float(meta["durian.accuracy.window"]), rows


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, dirs = sys.argv[1], sys.argv[2:]
    acc = defaultdict(list)  # (rate, phi, variant, dt) -> [(rel, err, starts, window, ref_dt)]
    for d in dirs:
        scene, starts, window, rows = load(d)
        ref_dt = next(r["dt"] for r in rows if r["reference"])
        for r in rows:
            if r["reference"] or not r["measured"] or r["variant"] != "euler-direct":
                continue
            key = (scene["shear_rate"], scene["phi"], r["variant"], r["dt"])
            acc[key].append((r["sxy_e_rel"], r["sxy_e_rel_err"], starts, window, ref_dt, scene["n"]))
    if not acc:
        sys.exit("no measured euler-direct rows")
    combined = {}
    print("shear_rate  phi     dt    rel<sxy_e>   ±1σ      starts x window (N, reference dt)")
    for key in sorted(acc):
        vals = acc[key]
        w = [1.0 / e**2 for _, e, *_ in vals]
        mean = sum(wi * v[0] for wi, v in zip(w, vals)) / sum(w)
        err = sum(w) ** -0.5
        combined[key] = (mean, err)
        desc = " + ".join(f"{s}x{win:g} (N {n}, ref {rd:g})" for _, _, s, win, rd, n in vals)
        print(f"{key[0]:<10g}  {key[1]:<6g} {key[3]:<5g} {100 * mean:+7.2f} %  {100 * err:5.2f} %   {desc}")
    rates = sorted({k[0] for k in combined}, reverse=True)
    fig, axes = plt.subplots(1, len(rates), figsize=(3.4 * len(rates), 3.4), squeeze=False, sharey=True)
    for ax, rate in zip(axes[0], rates):
        for phi in sorted({k[1] for k in combined if k[0] == rate}):
            pts = sorted((k[3], *combined[k]) for k in combined if k[0] == rate and k[1] == phi)
            dts = [p[0] for p in pts]
            ax.errorbar(dts, [100 * p[1] for p in pts], yerr=[100 * p[2] for p in pts],
                        marker="o", capsize=3, label=f"φ = {phi:g}")
        ax.axhspan(-1, 1, color="0.9", zorder=0)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlim(0.007, 1.5)
        ticks = [0.01, 0.03, 0.1, 0.3, 1]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("Δt (b/k)")
        ax.set_title(f"γ̇ = {rate:g}")
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("⟨σᵉxy⟩ − reference (%)")
    fig.suptitle("forward Euler, direct solver: time-step error (±1σ; grey: ±1 %)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"-> {out}")


if __name__ == "__main__":
    main()
