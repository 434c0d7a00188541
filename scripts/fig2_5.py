#!/usr/bin/env python3
"""Thesis Fig. 2.5: the non-affine velocity correlation C(y) = <v_x(0) v_x(y)> in stream-wise
lanes, from tables only.

Usage: python scripts/fig2_5.py RESULTS_DIR OUT.png [--min-pairs 0.1]

RESULTS_DIR is a results folder (its tables/ are read) or a folder holding the tables
themselves (docs/fig2_5/): corr.parquet and flow_curves.parquet (each job's box_size, L_y and
strain), written by `durian collect` for a sweep with `corr_every` (sweeps/fig2_5.toml).
Rows are the shear rates; columns: full Durian C(y)/C(0) against y, the same against y/L_y
(the thesis: the curves of all sizes collapse), and mean-field dissipation against y
(Olsson-Teitel: a dip whose position moves with φ). Colour = φ, line style = system size.

C(0) is the y = 0 bin of corr.parquet: the N self-pairs of every measurement (u_x², i.e. the
variance ⟨v_x²⟩ over all bubbles) plus the few i ≠ j pairs closer than one bin (≈ 0.2 % of its
count). Each seed's curve is normalised by its own C(0); seeds are then averaged, and with two
or more seeds the band is ±1 standard error of that mean. Bins holding fewer than --min-pairs
times the curve's median pair count are not drawn: in a lane 2 r_s wide, two bubbles (radii
1 and 1.4) can sit less than ~1.5 r_s apart along y only side by side across the whole lane,
so those bins hold ~1 pair per measurement (against ~50 further out), a geometrically
selected population (touching small bubbles) whose mean product is neither bounded by C(0)
nor resolved (C(y)/C(0) = 1.2–2.8 there at 10⁻⁵).

Also prints, per curve, the first zero crossing y0 of C(y), y0/L_y, and the pair counts of
bin 0 and of the dropped bins.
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

STYLES = ["-", "--", ":", "-."]


read = figstyle.read_parquet


def tables_dir(d):
    return d / "tables" if (d / "tables" / "corr.parquet").is_file() else d


def curves(cr, job_info, min_pairs):
    """{(dissipation, rate, L, phi): dict} with one normalised curve per seed, their mean and
    standard error, and the bins kept; L is the nominal `box_size`."""
    groups = {}
    for j in dict.fromkeys(cr["job"].tolist()):
        m = cr["job"] == j
        key = (str(cr["dissipation"][m][0]), float(cr["shear_rate"][m][0]),
               float(job_info[j]["box_size"]), float(cr["phi"][m][0]))
        groups.setdefault(key, []).append((j, m))
    out = {}
    for key, members in groups.items():
        y = np.unique(np.concatenate([cr["y"][m] for _, m in members]))
        per_seed, counts = [], np.zeros(len(y))
        for _, m in members:
            c = np.full(len(y), np.nan)
            i = np.searchsorted(y, cr["y"][m])
            c[i] = cr["c"][m]
            np.add.at(counts, i, cr["count"][m])
            if not np.isfinite(c[0]) or c[0] <= 0:
                continue
            per_seed.append(c / c[0])
        if not per_seed:
            continue
        per_seed = np.array(per_seed)
        mean = np.nanmean(per_seed, axis=0)
        se = None
        if len(per_seed) > 1:
            with np.errstate(invalid="ignore", divide="ignore"):
                good = np.isfinite(per_seed).sum(axis=0)
                dev = np.nansum((per_seed - mean) ** 2, axis=0)
                se = np.sqrt(dev / np.maximum(good - 1, 1) / np.maximum(good, 1))
                se[good < 2] = np.nan
        typical = np.median(counts[1:][counts[1:] > 0])
        keep = counts >= min_pairs * typical
        keep[0] = True
        j0 = members[0][0]
        n = int(cr["n"][members[0][1]][0])
        strain = job_info[j0]["strain"]
        # Measurements: bin 0 holds N self-pairs per measurement (plus a few close pairs).
        meas = int(counts[0] // (n * len(members)))
        out[key] = dict(y=y, c=mean, se=se, keep=keep, counts=counts, n=n,
                        ly=float(job_info[j0]["ly"]), seeds=len(per_seed),
                        strain=strain, meas=meas, typical=typical)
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
    p.add_argument("--min-pairs", type=float, default=0.1,
                   help="draw a bin only with at least this fraction of the curve's median "
                        "pair count (default 0.1)")
    args = p.parse_args(argv[1:])
    tables = tables_dir(args.results_dir)
    if not (tables / "corr.parquet").is_file():
        print(f"{tables}/corr.parquet missing: run the sweep (e.g. sweeps/fig2_5.toml), then "
              "durian collect", file=sys.stderr)
        return 1
    cr, meta = read(tables / "corr.parquet")
    fc, _ = read(tables / "flow_curves.parquet")
    job_info = {}
    for k, j in enumerate(fc["job"].tolist()):
        job_info[j] = dict(ly=fc["ly"][k],
                           box_size=fc["box_size"][k] if "box_size" in fc else
                           np.round(fc["ly"][k]),
                           strain=fc["strain_target"][k] if "strain_target" in fc else np.nan)
    missing = sorted(set(cr["job"].tolist()) - set(job_info))
    if missing:
        print(f"{len(missing)} job(s) of corr.parquet not in flow_curves.parquet: {missing[:3]}",
              file=sys.stderr)
        return 1
    data = curves(cr, job_info, args.min_pairs)
    rates = sorted({k[1] for k in data})
    phis = sorted({k[3] for k in data})
    sizes = sorted({k[2] for k in data})
    phi_colour = dict(zip(phis, figstyle.colours(len(phis))))
    size_style = dict(zip(sizes, STYLES))
    base = figstyle.base_scene(meta)
    fig, axes = plt.subplots(len(rates), 3, figsize=(14, 4.2 * len(rates)), squeeze=False)
    print("dissipation  rate      L      phi     seeds  y0      y0/L   bin0 pairs  "
          "self/meas  dropped bins (y<)  max C/C0 there")
    y_drop = []
    for row, rate in zip(axes, rates):
        for (diss, r, L, phi), d in sorted(data.items()):
            if r != rate:
                continue
            y, c, keep = d["y"], d["c"], d["keep"]
            kw = dict(color=phi_colour[phi], ls=size_style[L], lw=1.2)
            y0 = first_zero(y[keep], c[keep])
            # The excluded-volume bins: from y > 0 up to the first well-populated bin (a
            # partial last bin near L_y/2 may be dropped too, but is not part of this region).
            first = 1 + int(np.argmax(keep[1:]))
            dropped = np.zeros(len(y), bool)
            dropped[1:first] = True
            ymax_drop = y[dropped].max() if dropped.any() else 0.0
            spike = np.nanmax(c[dropped]) if dropped.any() else np.nan
            if dropped.any():
                y_drop.append(ymax_drop + 0.5 * base.get("corr_bin", 0.25))
            extra = d["counts"][0] - d["n"] * d["meas"] * d["seeds"]
            print(f"{diss:11s}  {rate:<8.3g}  {L:5.1f}  {phi:.4f}  {d['seeds']:5d}  "
                  f"{y0:6.2f}  {y0 / d['ly']:.3f}  {int(d['counts'][0]):10d}  "
                  f"{d['n'] * d['meas'] * d['seeds']:9d}+{int(extra):<4d}  "
                  f"{ymax_drop:5.2f} ({int(dropped.sum())} bins)  {spike:6.2f}")
            cols = [(row[0], y), (row[1], y / d["ly"])] if diss == "durian" else [(row[2], y)]
            for ax, xv in cols:
                yk, ck = xv[keep][1:], c[keep][1:]
                ax.plot(yk, ck, **kw)
                ax.plot([0], [1], "o", color=kw["color"], ms=3)
                if d["se"] is not None:
                    se = d["se"][keep][1:]
                    ax.fill_between(yk, ck - se, ck + se, color=kw["color"], alpha=0.2, lw=0)
        rs = figstyle.sci(rate)
        row[0].set(title=f"full Durian, γ̇ = {rs} k/b", xlabel="lane separation y [r_s]")
        row[1].set(title=f"full Durian, γ̇ = {rs} k/b, y rescaled by the box height L_y",
                   xlabel="y / L_y")
        row[2].set(title=f"mean-field dissipation, γ̇ = {rs} k/b",
                   xlabel="lane separation y [r_s]")
        for k, ax in enumerate(row):
            if not ax.lines:
                ax.set_visible(False)
                continue
            ax.axhline(0, color="0.5", lw=0.6)
            if y_drop and k != 1:
                ax.axvspan(0, max(y_drop), color="0.92", lw=0, zorder=0)
            ax.set_ylabel("C(y) / C(0)")
            ax.title.set_fontsize(9)
        if row[2].lines:
            row[2].set_xlim(-0.5, min(20, row[2].get_xlim()[1]))
            row[2].legend(handles=[Line2D([], [], color=phi_colour[phi], ls=size_style[L], lw=1.2,
                                          label=f"φ = {phi:g}, L = {L:g} r_s (N = {d['n']}), "
                                          f"{d['seeds']} seed")
                                   for (dd, r, L, phi), d in sorted(data.items())
                                   if dd != "durian" and r == rate],
                          fontsize=6.5, loc="upper right")
    # Legends: colour = φ; line style = L (with N and seeds).
    handles = [Line2D([], [], color=phi_colour[p], lw=1.5, label=f"φ = {p:g}") for p in phis]
    for L in sizes:
        ns = sorted({d["n"] for k, d in data.items() if k[2] == L})
        sd = sorted({d["seeds"] for k, d in data.items() if k[2] == L})
        dis = sorted({k[0] for k in data if k[2] == L})
        lab = (f"L = {L:g} r_s, N = {ns[0]}–{ns[-1]}, "
               + "/".join(f"{s} seed{'s' if s > 1 else ''}" for s in sd)
               + ("" if len(dis) > 1 else f" ({dis[0]})"))
        handles.append(Line2D([], [], color="0.3", ls=size_style[L], lw=1.2, label=lab))
    handles.append(Line2D([], [], color="0.3", marker="o", ls="none", ms=3,
                          label="C(0) = ⟨v_x²⟩ (normalisation)"))
    axes[0][0].legend(handles=handles, fontsize=6.5, loc="upper right")
    if y_drop:
        axes[0][0].text(0.02, 0.02, f"grey, y < {max(y_drop):.2f} r_s: < {args.min_pairs:.0%} "
                        "of the typical pair count\n(bubbles side by side across the lane; "
                        "not drawn)", transform=axes[0][0].transAxes, fontsize=6, color="0.3")
    strains = sorted({d["strain"] for d in data.values()})
    meas = sorted({d["meas"] for d in data.values()})
    frm = float(base.get("observe_from", 1.5))
    st = float(strains[-1]) if np.isfinite(strains[-1]) else float(base.get("strain", np.nan))
    fig.suptitle("non-affine velocity correlation C(y) = ⟨v_x(0) v_x(y)⟩ in stream-wise lanes "
                 "(thesis Fig. 2.5), y = |Δy| along the flow; units: r_s = small radius, "
                 "time b/k\n"
                 f"averaged over {st - frm:g} strain units (strain {frm:g}–{st:g}), C(y) every "
                 f"{base.get('corr_every', '?')} strain ({meas[0]}–{meas[-1]} measurements); "
                 f"lanes {base.get('corr_lane_width', 2):g} r_s wide, bins "
                 f"{base.get('corr_bin', 0.25):g} r_s; band: ±1 s.e. of the seed mean (where "
                 "≥ 2 seeds; one seed: no error bar)", fontsize=9)
    figstyle.save(fig, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
