#!/usr/bin/env python3
"""Step lengths of an adaptive run (integrator rkc or adaptive) against strain.

Usage: scripts/steps.py RUN_DIR [OUT.png]

RUN_DIR is a `durian run` output folder (or a sweep job folder) holding steps.parquet: one row
per sample interval with the number of accepted and rejected steps and the mean, shortest and
longest accepted step. The top panel draws the mean step with the min-max band (log scale) and
forward Euler's step (its stability bound capped at 1e-3 strain) for comparison; the bottom
panel the elastic shear stress of series.parquet on the same strain axis, so that the short
steps can be seen to sit where the stress drops (rearrangements). Writes RUN_DIR/steps.png by
default and prints a one-line summary.
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    d = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) > 2 else f"{d}/steps.png"
    steps = pq.read_table(f"{d}/steps.parquet").to_pydict()
    series = pq.read_table(f"{d}/series.parquet").to_pydict()
    scene = json.load(open(f"{d}/scene.json"))
    gd = scene["shear_rate"]
    euler_dt = min(1.0, 1e-3 / gd) if gd > 0 else 1.0
    strain = steps["strain"]
    fig, (ax, bx) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 5.5),
                                 gridspec_kw={"height_ratios": [3, 2]})
    ax.fill_between(strain, steps["dt_min"], steps["dt_max"], step="pre", color="#88ccee",
                    alpha=0.5, label="shortest to longest step")
    ax.step(strain, steps["dt_mean"], where="pre", color="#332288", lw=1.2,
            label="mean accepted step")
    ax.axhline(euler_dt, color="#cc6677", ls="--", lw=1,
               label=f"forward Euler, Δt = {euler_dt:g} b/k")
    ax.set_yscale("log")
    ax.set_ylabel("Δt  (b/k)")
    n_acc, n_rej = sum(steps["steps"]), sum(steps["rejected"])
    ax.set_title(
        f"{scene['integrator']}, dt_tol = {scene.get('dt_tol')} × RMS overlap: φ = {scene['phi']}, "
        f"γ̇ = {gd:.0e}, N = {scene['n']}\n{n_acc:.0f} steps, {n_rej:.0f} rejected",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="lower right")
    bx.plot(series["strain"], series["sxy_e"], color="#117733", lw=0.8)
    bx.set_ylabel("σᵉ_xy  (k)")
    bx.set_xlabel("strain γ")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    total_strain = strain[-1] - (series["strain"][0] if series["strain"] else 0.0)
    euler_steps = total_strain / (gd * euler_dt) if gd > 0 else float("nan")
    print(
        f"{out}: {n_acc:.0f} accepted, {n_rej:.0f} rejected steps; forward Euler would take "
        f"{euler_steps:.0f}; mean step {total_strain / gd / max(n_acc, 1):.3g} b/k"
    )


if __name__ == "__main__":
    main()
