#!/usr/bin/env python3
"""Thesis Fig. 2.6: PDFs of the relative velocity |Δv| of touching bubbles, from tables only.

Usage: python scripts/fig2_6.py RESULTS_DIR OUT.png [--component abs|x|y]

Reads RESULTS_DIR/tables/dv_hist.parquet (written by `durian collect` for a sweep with
`dv_every`, e.g. sweeps/fig2_6.toml). One panel per density, colour = shear rate (as the
thesis), and a last panel with every density at one rate. Histograms of several seeds of one
(φ, γ̇) are summed before normalising. The under- and overflow bins (zero width) are left out;
their share of the contacts is printed.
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


def pdfs(dv, component):
    """{(phi, rate): (centres, pdf, n_contacts, outside_fraction, N)} summed over seeds."""
    out = {}
    m = dv["component"] == component
    keys = sorted({(p, r) for p, r in zip(dv["phi"][m], dv["shear_rate"][m])})
    for phi, rate in keys:
        k = m & (dv["phi"] == phi) & (dv["shear_rate"] == rate)
        lo, hi, cnt = dv["bin_lo"][k], dv["bin_hi"][k], dv["count"][k].astype(float)
        # Sum the seeds bin by bin (every job of one point has the same bins).
        inner = hi > lo
        bins = {}
        for a, b, c in zip(lo[inner], hi[inner], cnt[inner]):
            bins[(a, b)] = bins.get((a, b), 0.0) + c
        total = cnt.sum()
        if total == 0 or not bins:
            continue
        ab = np.array(sorted(bins))
        c = np.array([bins[tuple(x)] for x in ab])
        width = ab[:, 1] - ab[:, 0]
        centre = np.sqrt(ab[:, 0] * ab[:, 1]) if (ab[:, 0] > 0).all() else ab.mean(axis=1)
        pdf = c / (total * width)
        outside = 1.0 - c.sum() / total
        out[(phi, rate)] = (centre, pdf, total, outside, int(dv["n"][k][0]))
    return out


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("results_dir", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--component", default="abs", choices=["abs", "x", "y"],
                   help="|Δv| (abs) or one component's magnitude")
    args = p.parse_args(argv[1:])
    path = args.results_dir / "tables" / "dv_hist.parquet"
    if not path.is_file():
        print(f"{path} missing: run the sweep (e.g. sweeps/fig2_6.toml), then durian collect",
              file=sys.stderr)
        return 1
    t = pq.read_table(path)
    dv = {n: (np.asarray(t.column(n).to_pylist()) if t.schema.field(n).type == "string"
              else t.column(n).to_numpy()) for n in t.schema.names}
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    data = pdfs(dv, args.component)
    if not data:
        print(f"{path}: no histogram of component {args.component}", file=sys.stderr)
        return 1
    phis = sorted({k[0] for k in data})
    rates = sorted({k[1] for k in data})
    rate_colour = dict(zip(rates, figstyle.colours(len(rates))))
    ncol = 3
    nrow = int(np.ceil((len(phis) + 1) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4 * ncol, 3.3 * nrow), squeeze=False,
                             sharex=True, sharey=True)
    label = {"abs": "|Δv|", "x": "|Δv_x|", "y": "|Δv_y|"}[args.component]
    for ax, phi in zip(axes.flat, phis):
        for rate in rates:
            if (phi, rate) not in data:
                continue
            c, pdf, total, outside, n = data[(phi, rate)]
            # Empty bins break the line instead of being bridged.
            ax.plot(c, np.where(pdf > 0, pdf, np.nan), "-", color=rate_colour[rate], lw=1.2,
                    label=f"γ̇ = {figstyle.sci(rate)}")
            if outside > 1e-3:
                print(f"phi {phi:g} rate {rate:g}: {outside:.2%} of contacts outside the bins")
        ax.set_title(f"φ = {phi:g} (N = {n})", fontsize=9)
        ax.legend(fontsize=6, loc="lower left")
    # Last panel: every density at the middle rate, colour = φ.
    ax = axes.flat[len(phis)]
    mid = rates[len(rates) // 2]
    for phi, col in zip(phis, figstyle.colours(len(phis))):
        if (phi, mid) in data:
            c, pdf, *_ = data[(phi, mid)]
            ax.plot(c, np.where(pdf > 0, pdf, np.nan), "-", color=col, lw=1.2, label=f"φ = {phi:g}")
    ax.set_title(f"all densities at γ̇ = {figstyle.sci(mid)} k/b", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    for ax in axes.flat[len(phis) + 1:]:
        ax.set_visible(False)
    for ax in axes.flat:
        ax.set(xscale="log", yscale="log")
    for ax in axes[-1]:
        ax.set_xlabel(f"relative velocity {label} of a contact [r_s k/b]")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"PDF of {label} [b/(r_s k)]")
    base = figstyle.base_scene(meta)
    fig.suptitle("Δv distributions (thesis Fig. 2.6): "
                 + figstyle.run_label(box=base.get("box_size"), strain=base.get("strain"),
                                      transient=base.get("transient"))
                 + f"; sampled every {base.get('dv_every', '?')} strain", fontsize=9)
    figstyle.save(fig, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
