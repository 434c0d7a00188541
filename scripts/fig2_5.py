#!/usr/bin/env python3
"""Thesis Fig. 2.5: the non-affine velocity correlation C(y) = <v_x(0) v_x(y)> in stream-wise
lanes, from tables only.

Usage: python scripts/fig2_5.py RESULTS_DIR OUT.png

Reads RESULTS_DIR/tables/corr.parquet and flow_curves.parquet (for each job's box length L_y;
written by `durian collect` for a sweep with `corr_every`, e.g. sweeps/fig2_5.toml). Rows are
the shear rates; columns: full Durian C(y)/C(0) against y, the same against y/L_y (the thesis:
the curves of all sizes collapse), and mean-field dissipation against y (Olsson-Teitel: a dip
whose position moves with φ). Colour = φ, line style = system size. Seeds of one point are
averaged weighting each by its pair count.

Also prints, per curve, the first zero crossing y0 of C(y) and y0/L_y: a size-independent
y0/L_y (and a φ-independent one) is the thesis' claim in numbers.
"""

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

import figstyle  # noqa: E402

STYLES = ["-", "--", ":", "-."]


def read(path):
    t = pq.read_table(path)
    cols = {n: (np.asarray(t.column(n).to_pylist()) if t.schema.field(n).type == "string"
                else t.column(n).to_numpy()) for n in t.schema.names}
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    return cols, meta


def curves(cr, ly_of_job, size_of_job):
    """{(dissipation, rate, L, phi): (y, C/C0, N, L_y)} with seeds merged by pair count; L is
    the nominal `box_size` (L_y, the exact box length, differs slightly with φ)."""
    groups = {}
    for j in dict.fromkeys(cr["job"].tolist()):
        m = cr["job"] == j
        key = (cr["dissipation"][m][0], cr["shear_rate"][m][0], size_of_job[j],
               cr["phi"][m][0])
        groups.setdefault(key, []).append(m)
    out = {}
    for key, masks in groups.items():
        y = np.unique(np.concatenate([cr["y"][m] for m in masks]))
        num = np.zeros(len(y))
        den = np.zeros(len(y))
        for m in masks:
            i = np.searchsorted(y, cr["y"][m])
            np.add.at(num, i, cr["c"][m] * cr["count"][m])
            np.add.at(den, i, cr["count"][m])
        c = np.where(den > 0, num / np.maximum(den, 1), np.nan)
        if not np.isfinite(c[0]) or c[0] == 0:
            continue
        n = int(cr["n"][masks[0]][0])
        ly = float(np.mean([ly_of_job[j] for j in cr["job"][masks[0]][:1]]))
        out[key] = (y, c / c[0], n, ly)
    return out


def first_zero(y, c):
    s = np.where((c[:-1] > 0) & (c[1:] <= 0))[0]
    if not len(s):
        return np.nan
    i = s[0]
    return y[i] + (y[i + 1] - y[i]) * c[i] / (c[i] - c[i + 1])


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("results_dir", type=Path)
    p.add_argument("out", type=Path)
    args = p.parse_args(argv[1:])
    tables = args.results_dir / "tables"
    if not (tables / "corr.parquet").is_file():
        print(f"{tables}/corr.parquet missing: run the sweep (e.g. sweeps/fig2_5.toml), then "
              "durian collect", file=sys.stderr)
        return 1
    cr, meta = read(tables / "corr.parquet")
    fc, _ = read(tables / "flow_curves.parquet")
    ly_of_job = dict(zip(fc["job"].tolist(), fc["ly"]))
    nominal = fc["box_size"] if "box_size" in fc else np.round(fc["ly"])
    size_of_job = dict(zip(fc["job"].tolist(), nominal))
    data = curves(cr, ly_of_job, size_of_job)
    rates = sorted({k[1] for k in data})
    phis = sorted({k[3] for k in data})
    sizes = sorted({k[2] for k in data})
    phi_colour = dict(zip(phis, figstyle.colours(len(phis))))
    size_style = dict(zip(sizes, STYLES))
    fig, axes = plt.subplots(len(rates), 3, figsize=(13, 3.6 * len(rates)), squeeze=False)
    print("dissipation  rate      L      phi    y0      y0/L")
    for row, rate in zip(axes, rates):
        for (diss, r, L, phi), (y, c, n, ly) in sorted(data.items()):
            if r != rate:
                continue
            kw = dict(color=phi_colour[phi], ls=size_style[L], lw=1.2)
            lab = f"φ = {phi:g}, L = {L:g} (N = {n})"
            y0 = first_zero(y, c)
            print(f"{diss:11s}  {rate:<8.3g}  {L:5.1f}  {phi:.4f}  {y0:6.2f}  {y0 / ly:.3f}")
            if diss == "durian":
                row[0].plot(y, c, label=lab, **kw)
                row[1].plot(y / ly, c, label=lab, **kw)
            else:
                row[2].plot(y, c, label=lab, **kw)
        rs = figstyle.sci(rate)
        row[0].set(title=f"full Durian, γ̇ = {rs} k/b", xlabel="lane separation y [r_s]")
        row[1].set(title=f"full Durian, γ̇ = {rs} k/b, rescaled by the box",
                   xlabel="y / L_y")
        row[2].set(title=f"mean-field dissipation, γ̇ = {rs} k/b",
                   xlabel="lane separation y [r_s]")
        for ax in row:
            if not ax.lines:
                ax.text(0.5, 0.5, "no finished job in the tables", transform=ax.transAxes,
                        ha="center", color="0.4", fontsize=8)
            ax.axhline(0, color="0.5", lw=0.6)
            ax.set_ylabel("C(y) / C(0)")
            if ax.lines[1:]:
                ax.legend(fontsize=6)
            ax.title.set_fontsize(9)
    base = figstyle.base_scene(meta)
    fig.suptitle("non-affine velocity correlation C(y) = ⟨v_x(0) v_x(y)⟩ in lanes of width "
                 f"{base.get('corr_lane_width', 2):g} r_s (thesis Fig. 2.5); "
                 + figstyle.run_label(strain=base.get("strain"), transient=base.get("transient"))
                 + f", C(y) every {base.get('corr_every', '?')} strain, "
                 + f"{len(np.unique(cr['seed']))} seed(s)", fontsize=9)
    figstyle.save(fig, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
