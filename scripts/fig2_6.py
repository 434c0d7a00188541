#!/usr/bin/env python3
"""Thesis Fig. 2.6: PDFs of the relative velocity |Δv| of touching bubbles, from tables only.

Usage: python scripts/fig2_6.py RESULTS_DIR OUT.png [--component abs|x|y]

RESULTS_DIR is a results folder (its tables/ are read) or a folder holding the tables
themselves (docs/fig2_6/): dv_hist.parquet and flow_curves.parquet (each job's `epsilon`,
box and strain), written by `durian collect` for a sweep with `dv_every` (sweeps/fig2_6.toml).

Top rows: one panel per density at the default regularizing drag ε = 10⁻⁶, colour = shear
rate (as the thesis), and a panel with every density against |Δv|/γ̇ at the slowest rate
and at 10⁻³ (the upper tails). A triangle on the top edge marks ε·γ̇ for each rate; below
100·ε·γ̇ the line is dotted (floating clusters). Bottom row: the fraction of contacts per
decade at ε = 10⁻⁷, 10⁻⁶, 10⁻⁵ (where the sweep has them), against |Δv| and against
|Δv|/(ε·γ̇). The low-|Δv| population (contacts inside clusters that touch nothing else,
carried only by the drag ε toward the affine flow) sits at |Δv| ≈ (2–10)·ε·γ̇: it moves with
ε, so its position is the regularization's, not the foam's.

Histograms of several seeds of one (φ, γ̇, ε) are summed before normalising. The under- and
overflow rows (zero width) are left out; their share is printed. Bands: ±1 counting (Poisson)
error of each bin; contacts of one sample are correlated, so they understate the true error.

Also prints, per point: contact samples, the weights below 10⁻²·γ̇ and 10⁻³·γ̇ (the floating
population), the |Δv| of its peak and its median (below 10⁻³·γ̇), the median over ε·γ̇, and
the weight below 10⁻⁶ k r_s/b.
"""

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

import figstyle  # noqa: E402

EPS_DEFAULT = 1e-6
# |Δv| below FLOAT_CUT·ε·γ̇ is drawn dotted in the top rows: the floating clusters' population,
# which the ε row shows spans ~0.1–100 ε·γ̇.
FLOAT_CUT = 100.0
RATE_STYLES = ["-", "--", ":", "-."]


read = figstyle.read_parquet


def tables_dir(d):
    return d / "tables" if (d / "tables" / "dv_hist.parquet").is_file() else d


def pdfs(dv, component, eps_of_job):
    """{(phi, rate, eps): dict(c, pdf, err, cnt, total, outside, n, seeds)} summed over seeds."""
    out = {}
    comp = np.asarray(dv["component"]).astype(str)
    m = comp == component
    jobs = np.asarray(dv["job"]).astype(str)
    eps = np.array([eps_of_job.get(j, EPS_DEFAULT) for j in jobs])
    keys = sorted({(p, r, e) for p, r, e in zip(dv["phi"][m], dv["shear_rate"][m], eps[m])})
    for phi, rate, e in keys:
        k = m & (dv["phi"] == phi) & (dv["shear_rate"] == rate) & (eps == e)
        lo, hi, cnt = dv["bin_lo"][k], dv["bin_hi"][k], dv["count"][k].astype(float)
        inner = (hi > lo) & (lo > 0)  # not the underflow row [0, dv_min) nor the overflow one
        bins = {}
        for a, b, c in zip(lo[inner], hi[inner], cnt[inner]):
            bins[(a, b)] = bins.get((a, b), 0.0) + c
        total = cnt.sum()
        if total == 0 or not bins:
            continue
        ab = np.array(sorted(bins))
        c = np.array([bins[tuple(x)] for x in ab])
        width = ab[:, 1] - ab[:, 0]
        centre = np.sqrt(ab[:, 0] * ab[:, 1])
        out[(phi, rate, e)] = dict(c=centre, lo=ab[:, 0], hi=ab[:, 1], cnt=c,
                                   pdf=c / (total * width), err=np.sqrt(c) / (total * width),
                                   total=total, outside=1.0 - c.sum() / total,
                                   n=int(dv["n"][k][0]),
                                   seeds=len(np.unique(np.asarray(dv["seed"][k]))))
    return out


def low_population(d, rate):
    """Weights below 10⁻²·γ̇ and 10⁻³·γ̇, and the |Δv| of the fullest log bin below 10⁻³·γ̇
    (the main distribution's lower tail reaches 10⁻²·γ̇ at the highest rates)."""
    w2 = d["cnt"][d["hi"] <= 1e-2 * rate].sum() / d["total"]
    low = d["hi"] <= 1e-3 * rate
    w = d["cnt"][low].sum() / d["total"]
    if not (low & (d["cnt"] > 0)).any():
        return w2, w, np.nan, np.nan
    i = np.argmax(np.where(low, d["cnt"], -1))
    # Median of the population, interpolated in log |Δv| inside its bin.
    cum = np.cumsum(np.where(low, d["cnt"], 0))
    k = int(np.searchsorted(cum, 0.5 * cum[-1]))
    before = cum[k - 1] if k else 0.0
    frac = (0.5 * cum[-1] - before) / max(d["cnt"][k], 1)
    med = d["lo"][k] * (d["hi"][k] / d["lo"][k]) ** frac
    return w2, w, d["c"][i], med


def draw(ax, d, x=None, per_decade=False, **kw):
    """The PDF (or, per_decade, the fraction of contacts per decade of |Δv|, which shows
    weights: a population at tiny |Δv| has a huge PDF however few contacts it holds) with its
    ±1 counting-error band; empty bins break the line."""
    x = d["c"] if x is None else x
    scale = (d["total"] * np.log10(d["hi"] / d["lo"])) / (d["total"] * (d["hi"] - d["lo"]))
    f = 1.0 / scale if per_decade else np.ones(len(x))
    y, e = d["pdf"] * f, d["err"] * f
    ax.plot(x, np.where(y > 0, y, np.nan), **kw)
    ax.fill_between(x, np.where(y > e, y - e, np.nan), np.where(y > 0, y + e, np.nan),
                    color=kw.get("color"), alpha=0.18, lw=0)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("results_dir", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--component", default="abs", choices=["abs", "x", "y"],
                   help="|Δv| (abs) or one component's magnitude")
    args = p.parse_args(argv[1:])
    tables = tables_dir(args.results_dir)
    path = tables / "dv_hist.parquet"
    if not path.is_file():
        print(f"{path} missing: run the sweep (e.g. sweeps/fig2_6.toml), then durian collect",
              file=sys.stderr)
        return 1
    dv, meta = read(path)
    fc, _ = read(tables / "flow_curves.parquet")
    eps_of_job = dict(zip(fc["job"].tolist(),
                          fc["epsilon"] if "epsilon" in fc else [EPS_DEFAULT] * len(fc["job"])))
    data = pdfs(dv, args.component, eps_of_job)
    if not data:
        print(f"{path}: no histogram of component {args.component}", file=sys.stderr)
        return 1
    base = figstyle.base_scene(meta)
    label = {"abs": "|Δv|", "x": "|Δv_x|", "y": "|Δv_y|"}[args.component]

    print("phi     rate     eps      contacts   w(<1e-2 rate)  w(<1e-3 rate)  low peak   "
          "low median  median/(eps rate)  w(<1e-6)  outside")
    for (phi, rate, e), d in sorted(data.items()):
        w2, w3, pk, med = low_population(d, rate)
        w6 = d["cnt"][d["hi"] <= 1e-6].sum() / d["total"]
        print(f"{phi:<7g} {rate:<8.0e} {e:<8.0e} {int(d['total']):9d}  {w2:13.5f}  {w3:13.5f}  "
              f"{pk:9.2e}  {med:10.2e}  {med / (e * rate):17.2f}  {w6:8.5f}  "
              f"{d['outside']:.2e}")

    main_pts = {(p_, r): d for (p_, r, e), d in data.items() if e == EPS_DEFAULT}
    phis = sorted({k[0] for k in main_pts})
    rates = sorted({k[1] for k in main_pts})
    rate_colour = dict(zip(rates, figstyle.colours(len(rates))))
    eps_pts = sorted({(p_, r) for (p_, r, e) in data if e != EPS_DEFAULT})
    epss = sorted({k[2] for k in data})
    ncol = 3
    nrow_top = int(np.ceil((len(phis) + 1) / ncol))
    nrow = nrow_top + (1 if eps_pts else 0)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow), squeeze=False)
    top = axes[:nrow_top].flat
    xlim = (float(base.get("dv_min", 1e-9)), 10.0)
    for ax, phi in zip(top, phis):
        for rate in rates:
            if (phi, rate) not in main_pts:
                continue
            d = main_pts[(phi, rate)]
            # Below 100·ε·γ̇: the floating clusters (dotted), whose |Δv| is set by ε.
            cut = FLOAT_CUT * EPS_DEFAULT * rate
            fl = d["hi"] <= cut
            draw(ax, {k: (v[~fl] if isinstance(v, np.ndarray) else v) for k, v in d.items()},
                 color=rate_colour[rate], lw=1.2, label=f"γ̇ = {figstyle.sci(rate)} k/b")
            draw(ax, {k: (v[fl] if isinstance(v, np.ndarray) else v) for k, v in d.items()},
                 color=rate_colour[rate], lw=0.9, ls=":")
            ax.plot([EPS_DEFAULT * rate], [1], "v", color=rate_colour[rate], ms=5,
                    transform=ax.get_xaxis_transform(), clip_on=False)
            if d["outside"] > 1e-3:
                print(f"phi {phi:g} rate {rate:g}: {d['outside']:.2%} of contacts outside the bins")
        ax.set_title(f"φ = {phi:g} (N = {d['n']}), ε = {figstyle.sci(EPS_DEFAULT)} b", fontsize=9)
        h, _ = ax.get_legend_handles_labels()
        h.append(Line2D([], [], color="0.3", ls=":", lw=0.9,
                        label=f"|Δv| < {FLOAT_CUT:g}·ε·γ̇: floating\nclusters, moves with ε"))
        ax.legend(handles=h, fontsize=6, loc="lower left", title="▼: ε·γ̇ of that rate",
                  title_fontsize=6)
    # Last panel: every density, |Δv|/γ̇ at the slowest rate and at 10⁻³ (the tails).
    ax = top[len(phis)]
    cmp_rates = [r for r in (rates[0], 1e-3) if r in rates][:2]
    cmp_style = dict(zip(cmp_rates, ["-", "--"]))
    for phi, col in zip(phis, figstyle.colours(len(phis))):
        for r in cmp_rates:
            if (phi, r) in main_pts:
                d = main_pts[(phi, r)]
                keep = d["lo"] >= FLOAT_CUT * EPS_DEFAULT * r
                dd = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in d.items()}
                dd = dict(dd, pdf=dd["pdf"] * r, err=dd["err"] * r)
                draw(ax, dd, x=dd["c"] / r, color=col, ls=cmp_style[r], lw=1.1,
                     label=f"φ = {phi:g}" if r == cmp_rates[0] else None)
    h, _ = ax.get_legend_handles_labels()
    h += [Line2D([], [], color="0.3", ls=cmp_style[r], lw=1.1,
                 label=f"γ̇ = {figstyle.sci(r)} k/b") for r in cmp_rates]
    ax.legend(handles=h, fontsize=6, loc="lower left")
    ax.set_title("all densities, |Δv| / γ̇: the upper tail grows with φ at low rate",
                 fontsize=9)
    top_scaled = ax
    for ax in list(top)[len(phis) + 1:]:
        ax.set_visible(False)
    for ax in axes[:nrow_top].flat:
        ax.set_xlim(*xlim)
        ax.set_xlabel(f"{label} of a contact [k r_s/b]", fontsize=8)
        ax.set_ylabel(f"PDF of {label} [b/(k r_s)]", fontsize=8)
    top_scaled.set_xlim(1e-2, 1e3)
    top_scaled.set_xlabel(f"{label} / γ̇ [r_s]", fontsize=8)
    top_scaled.set_ylabel(f"PDF of {label}/γ̇ [1/r_s]", fontsize=8)

    if eps_pts:
        eps_colour = dict(zip(epss, ["#009E73", "#000000", "#CC79A7"][:len(epss)]
                              if len(epss) <= 3 else figstyle.colours(len(epss))))
        ephis = sorted({p_ for p_, _ in eps_pts})
        erates = sorted({r for _, r in eps_pts})
        rstyle = dict(zip(erates, RATE_STYLES))
        row = axes[nrow_top]
        for ax, phi in zip(row, ephis):
            for rate in erates:
                for e in epss:
                    if (phi, rate, e) in data:
                        d = data[(phi, rate, e)]
                        draw(ax, d, per_decade=True, color=eps_colour[e], ls=rstyle[rate],
                             lw=1.1)
                        ax.plot([e * rate], [1], "v", color=eps_colour[e], ms=5,
                                transform=ax.get_xaxis_transform(), clip_on=False)
            ax.set_title(f"φ = {phi:g}: regularizing drag ε 10× smaller and larger", fontsize=9)
            ax.set_xlim(*xlim)
            ax.set_xlabel(f"{label} of a contact [k r_s/b]", fontsize=8)
            ax.set_ylabel("fraction of contacts per decade", fontsize=8)
        ax = row[len(ephis)] if len(ephis) < ncol else None
        if ax is not None:
            for (phi, rate) in eps_pts:
                for e in epss:
                    if (phi, rate, e) in data:
                        d = data[(phi, rate, e)]
                        draw(ax, d, x=d["c"] / (e * rate), per_decade=True,
                             color=eps_colour[e], ls=rstyle[rate], lw=1.0)
            ax.set_xlim(1e-3, 1e9)
            ax.axvspan(1e-3, 1e2, color="0.93", lw=0, zorder=0)
            ax.text(0.03, 0.93, "floating clusters:\n|Δv| ≈ ε·γ̇ × O(1–10)", fontsize=6.5,
                    transform=ax.transAxes, va="top")
            ax.set_title(f"both densities, {label} / (ε·γ̇): the low peak collapses", fontsize=9)
            ax.set_xlabel(f"{label} / (ε·γ̇) [r_s]", fontsize=8)
            ax.set_ylabel("fraction of contacts per decade", fontsize=8)
        for ax in row[len(ephis) + 1:]:
            ax.set_visible(False)
        handles = [Line2D([], [], color=eps_colour[e], lw=1.5, label=f"ε = {figstyle.sci(e)} b")
                   for e in epss]
        handles += [Line2D([], [], color="0.3", ls=rstyle[r], lw=1.1,
                           label=f"γ̇ = {figstyle.sci(r)} k/b") for r in erates]
        row[0].legend(handles=handles, fontsize=6, loc="lower center",
                      title="▼: ε·γ̇", title_fontsize=6)
    for k, ax in enumerate(axes.flat):
        if ax.get_visible():
            figstyle.log_log(ax)
            ax.set_ylim(1e-6 if k >= nrow_top * ncol or ax is top_scaled
                        else 1e-4 / max(rates), None)
            ax.tick_params(labelsize=7)
    frm = float(base.get("observe_from", 1.5))
    st = float(base.get("strain", np.nan))
    every = float(base.get("dv_every", np.nan))
    seeds = sorted({d["seeds"] for d in data.values()})
    nsamp = int(round((st - frm) / every)) + 1
    per = sorted(d["total"] / nsamp for d in data.values())
    fig.suptitle("relative velocity of touching bubbles (thesis Fig. 2.6), full Durian "
                 "dissipation. The low-|Δv| population at |Δv| ≈ ε·γ̇ moves with the "
                 "regularizing drag ε:\nregularization, not foam physics. "
                 f"L = {base.get('box_size', '?'):g} r_s, N = "
                 f"{min(d['n'] for d in data.values())}–{max(d['n'] for d in data.values())}, "
                 f"{seeds[-1]} seed per point; averaged over {st - frm:g} strain units "
                 f"(strain {frm:g}–{st:g}), a sample every {every:g} strain ({nsamp} samples, "
                 f"{per[0]:.0f}–{per[-1]:.0f} contacts each);\nbands: ±1 counting error "
                 "(understated: the contacts of one sample are correlated)", fontsize=9)
    figstyle.save(fig, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
