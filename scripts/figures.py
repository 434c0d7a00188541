#!/usr/bin/env python3
"""Draw the thesis-style figures of a collected sweep from its Parquet tables only.

Usage: python scripts/figures.py RESULTS_DIR [--phi 0.87] [--rate 1e-4]

Reads RESULTS_DIR/tables/*.parquet (written by `durian collect`) and writes PNGs to
RESULTS_DIR/figures/:

  stresses.png     Fig. 2.3 analogue: elastic, viscous, total shear stress vs shear rate at the
                   phi closest to --phi (a) and vs phi at the rate closest to --rate (b)
  flow_curves.png  Fig. 2.4 analogue: |sigma^e_xy| vs shear rate per phi, slope-1/2 and
                   Newtonian (slope-1) guides
  collapse.png     Olsson-Teitel collapse with the per-branch guide curves, and below it each
                   point's residual: ln y minus the other curves of its branch (the terms of
                   the quality S, whose band ±S is shaded)
  series.png       sigma^e_xy(strain) of the lowest (and, for <= 3 densities, the fastest)
                   rate per phi, with the end of the dropped transient
  corr.png         C(y)/C(0) per job            (only when tables/corr.parquet exists)
  dv_pdf.png       PDFs of velocity differences (only when tables/dv_hist.parquet exists)

Error bars are one standard error (where none shows, it is smaller than the marker). Log axes
plot |mean|; points whose mean is negative are drawn with an 'x' marker, zero means are
skipped. Incomplete points (a job not finished) are drawn with open circles, unreliable ones
(an error bar that failed the length checks, or a drifting series) with open diamonds; a
second legend explains the markers present. Colours are Okabe-Ito (colour-blind safe).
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


def load(tables, name):
    path = tables / name
    if not path.is_file():
        return None, {}
    t = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    cols = {}
    for n in t.schema.names:
        col = t.column(n)
        cols[n] = np.asarray(col.to_pylist()) if col.type in ("string", "large_string") else col.to_numpy()
    return cols, meta


def unit(tables, name, column):
    t = pq.read_schema(tables / name)
    md = t.field(column).metadata or {}
    return md.get(b"unit", b"").decode()


def log_errorbar(ax, x, mean, err, *, kinds=None, **kw):
    """Error bars on log axes: |mean|, 'x' for negative means, zeros skipped; `kinds` are the
    (good, incomplete, unreliable) masks of figstyle.point_kinds (filled, open, open diamond).
    Returns the kinds drawn, for figstyle.marker_legend."""
    x, mean, err = map(np.asarray, (x, mean, err))
    n = len(x)
    good, inc, unrel = kinds if kinds is not None else (np.ones(n, bool), np.zeros(n, bool),
                                                         np.zeros(n, bool))
    order = np.argsort(x)
    x, mean, err = x[order], mean[order], err[order]
    good, inc, unrel = good[order], inc[order], unrel[order]
    color = kw.pop("color", None)
    label = kw.pop("label", None)
    ok = mean != 0
    a = np.abs(mean)
    # A bar reaching below zero cannot be drawn on a log axis; clip it just above zero.
    lower = np.minimum(err, a * (1 - 1e-3))
    line = ax.plot(x[ok], a[ok], "-", color=color, lw=1, alpha=0.6)[0]
    color = line.get_color()
    pos, neg = ok & (mean > 0), ok & (mean < 0)
    styles = ((pos & good, "o", color), (pos & inc, "o", "none"), (pos & unrel, "D", "none"),
              (neg, "x", color))
    for mask, marker, face in styles:
        if mask.any():
            ax.errorbar(x[mask], a[mask], yerr=[lower[mask], err[mask]], fmt=marker,
                        color=color, mfc=face, ms=4, capsize=2, lw=1, **kw)
    ax.plot([], [], "o-", color=color, label=label, ms=4)
    return {"incomplete": bool((ok & inc).any()), "unreliable": bool((pos & unrel).any()),
            "negative": bool(neg.any())}


def merge_kinds(*ds):
    out = {}
    for d in ds:
        for k, v in d.items():
            out[k] = out.get(k, False) or v
    return out


def box_label(fc, fp, base):
    """The box of the jobs as it was, not the `box_size` asked for: φ fine-tunes it, and a
    fixed `n` sets it (N = 400 at φ ≈ 0.84 is L ≈ 47, whatever the default box_size). Each job's
    resolved lx, ly from flow_curves.parquet; without that table, the box that N bubbles of the
    base scene's radii fill at each point's φ (lx·ly = π(N_s + N_l·ratio²)/φ), marked '≈'."""
    def rng(v):
        lo, hi = f"{v.min():.3g}", f"{v.max():.3g}"
        return lo if lo == hi else f"{lo}–{hi}"

    if fc is not None and "lx" in fc and len(fc["lx"]):
        lx = np.asarray(fc["lx"], float)
        ly = np.asarray(fc["ly"], float) if "ly" in fc else lx
        if np.allclose(lx, ly, rtol=1e-3):
            return f"L = {rng(lx)} r_s"
        return f"L_x × L_y = {rng(lx)} × {rng(ly)} r_s"
    try:
        n, phi = np.asarray(fp["n"], float), np.asarray(fp["phi"], float)
        f, ratio = float(base["small_fraction"]), float(base["radius_ratio"])
        aspect = float(base.get("aspect", 1.0))
    except (KeyError, TypeError, ValueError):
        return fp["box_size"] if "box_size" in fp else base.get("box_size")
    lx = np.sqrt(np.pi * n * (f + (1 - f) * ratio**2) / phi / aspect)
    if abs(aspect - 1) < 1e-9:
        return f"L ≈ {rng(lx)} r_s"
    return f"L_x × L_y ≈ {rng(lx)} × {rng(aspect * lx)} r_s"


def provenance(fp, meta, fc=None):
    """N, L, strain and seeds of a flow_points table, for figstyle.annotate; L from the jobs'
    own boxes when flow_curves (`fc`) is given."""
    base = figstyle.base_scene(meta)
    strain = fp["strain"][0] if "strain" in fp else base.get("strain")
    return figstyle.run_label(n=fp["n"], box=box_label(fc, fp, base), strain=strain,
                              transient=base.get("transient"), seeds=fp.get("seeds"))


def nearest(values, target):
    u = np.unique(values)
    return u[np.argmin(np.abs(u - target))]


# The thesis' φ_J (§3.3.2), drawn for comparison; this sweep's own value, when its collapse
# was fitted, is drawn beside it.
PHI_J_THESIS = 0.8423


def fig_stresses(fp, meta, tables, out, phi_target, rate_target, fc=None, cmeta=None):
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 5.6))
    su = unit(tables, "flow_points.parquet", "sxy_e")
    parts = (("sxy_e", "elastic σᵉ"), ("sxy_v", "viscous σᵛ"), ("sxy_tot", "total σ"))
    phi0 = nearest(fp["phi"], phi_target)
    m = fp["phi"] == phi0
    drawn = {}
    for (q, lab), c in zip(parts, figstyle.PART_COLOURS.values()):
        drawn = merge_kinds(drawn, log_errorbar(a, fp["shear_rate"][m], fp[q][m],
                                                fp[q + "_err"][m],
                                                kinds=figstyle.point_kinds(fp, m, q), color=c,
                                                label=lab))
    r = np.sort(np.unique(fp["shear_rate"][m]))
    if len(r):
        v = np.abs(fp["sxy_v"][m])
        k = np.argmax(r)
        ref = v[np.argsort(fp["shear_rate"][m])][k] / r[k] if r[k] > 0 else 1
        a.plot(r, ref * r, ":", color=figstyle.PART_COLOURS["viscous"], label="∝ γ̇ (Newtonian)")
    # The collapse fits only γ̇ < 10⁻² (its default window, as thesis §2.3.1): shade the rest.
    if len(r) and r.max() >= 1e-2:
        a.axvspan(1e-2, 1e3, color="0.92", zorder=0, label="γ̇ ≥ 10⁻²: not used by the collapse fit")
        a.set_xlim(r.min() / 1.6, r.max() * 1.6)
    a.set(xscale="log", yscale="log", xlabel="shear rate γ̇ [k/b]",
          ylabel=f"shear stress |σ_xy| [{su}]", title=f"(a) φ = {phi0:g}")
    # Both legends below the panel, where they hide no point.
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0, -0.17), ncol=2)
    figstyle.marker_legend(a, drawn, loc="upper right", bbox_to_anchor=(1, -0.38))
    rate0 = nearest(fp["shear_rate"], rate_target)
    m = fp["shear_rate"] == rate0
    drawn = {}
    for (q, lab), c in zip(parts, figstyle.PART_COLOURS.values()):
        drawn = merge_kinds(drawn, log_errorbar(b, fp["phi"][m], fp[q][m], fp[q + "_err"][m],
                                                kinds=figstyle.point_kinds(fp, m, q), color=c,
                                                label=lab))
    b.axvline(PHI_J_THESIS, ls="--", color="gray", lw=1,
              label=f"φ_J = {PHI_J_THESIS} (the thesis' value, §3.3.2)")
    if cmeta and cmeta.get("params_source") == "fit" and "phi_j" in cmeta:
        b.axvline(float(cmeta["phi_j"]), ls="-.", color="0.3", lw=1,
                  label=f"φ_J = {float(cmeta['phi_j']):.4f} (this sweep's collapse fit)")
    b.set(yscale="log", xlabel="packing fraction φ", ylabel=f"shear stress |σ_xy| [{su}]",
          title=f"(b) γ̇ = {figstyle.sci(rate0)} k/b")
    # Both legends below the panel, where they hide no point.
    b.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0, -0.17), ncol=2)
    figstyle.marker_legend(b, drawn, loc="upper right", bbox_to_anchor=(1, -0.38))
    fig.suptitle(provenance(fp, meta, fc), fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "stresses.png", dpi=120)
    plt.close(fig)


def fig_flow_curves(fp, meta, tables, out, fc=None):
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    su = unit(tables, "flow_points.parquet", "sxy_e")
    phis = np.unique(fp["phi"])
    drawn = {}
    for phi, c in zip(phis, figstyle.colours(len(phis))):
        m = fp["phi"] == phi
        drawn = merge_kinds(drawn, log_errorbar(ax, fp["shear_rate"][m], fp["sxy_e"][m],
                                                fp["sxy_e_err"][m],
                                                kinds=figstyle.point_kinds(fp, m, "sxy_e"),
                                                color=c,
                                                label=f"φ = {phi:g}"))
    r = np.unique(fp["shear_rate"])
    r = r[r > 0]
    s = np.abs(fp["sxy_e"])
    if len(r) > 1 and (s > 0).any():
        rg = np.geomspace(r.min(), r.max(), 20)
        # Guides offset from the data so they stay visible: ×2 above the fastest point, ×½
        # below the slowest point of the lowest density, the Newtonian one over two decades.
        top = np.max(s[fp["shear_rate"] == r.max()])
        ax.plot(rg, 2 * top * (rg / r.max()) ** 0.5, "--", color="0.4", label="slope 1/2")
        low = fp["phi"] == phis.min()
        lo = np.abs(fp["sxy_e"][low & (fp["shear_rate"] == r.min())])
        if len(lo):
            rn = rg[rg <= r.min() * 100]
            ax.plot(rn, 0.5 * lo.max() * rn / r.min(), ":", color="0.4",
                    label="slope 1 (Newtonian)")
        ax.set_ylim(s[s > 0].min() / 3, s.max() * 3)
    ax.set(xscale="log", yscale="log", xlabel="shear rate γ̇ [k/b]",
           ylabel=f"elastic shear stress |σᵉ_xy| [{su}]")
    ax.set_title("flow curves\n" + provenance(fp, meta, fc), fontsize=9)
    ax.legend(fontsize=7, loc="upper left", ncol=2 if len(phis) > 5 else 1)
    figstyle.marker_legend(ax, drawn)
    fig.tight_layout()
    fig.savefig(out / "flow_curves.png", dpi=120)
    plt.close(fig)


def collapse_residuals(co):
    """Per point: the mean of ln y minus the other curves of its branch, linearly interpolated
    in ln x where they cover the point (the terms of the quality S); NaN where none covers it."""
    lx, ly = np.log(co["x"]), np.log(co["y"])
    res = np.full(len(lx), np.nan)
    for i in range(len(lx)):
        diffs = []
        for phi in np.unique(co["phi"]):
            m = (co["phi"] == phi) & (co["branch"] == co["branch"][i])
            if phi == co["phi"][i] or m.sum() < 2:
                continue
            o = np.argsort(lx[m])
            xs, ys = lx[m][o], ly[m][o]
            if xs[0] <= lx[i] <= xs[-1]:
                diffs.append(ly[i] - np.interp(lx[i], xs, ys))
        if diffs:
            res[i] = np.mean(diffs)
    return res


def point_flags(co, fp, quantity=None):
    """(incomplete, unreliable) per collapse row, from the flow point it came from, by the
    collapsed quantity's own flag."""
    n = len(co["phi"])
    inc, unrel = np.zeros(n, bool), np.zeros(n, bool)
    if fp is None:
        return inc, unrel
    _, fi, fu = figstyle.point_kinds(fp, None, quantity)
    index = {(p, r, k): i for i, (p, r, k) in enumerate(zip(fp["phi"], fp["shear_rate"], fp["n"]))}
    for i, key in enumerate(zip(co["phi"], co["shear_rate"], co["n"])):
        j = index.get(key)
        if j is not None:
            inc[i], unrel[i] = fi[j], fu[j]
    return inc, unrel


def fig_collapse(co, meta, out, fp=None, fc=None, fmeta=None):
    phis = np.unique(co["phi"])
    res = collapse_residuals(co)
    # The residual panel only when some curve overlaps another of its branch (S defined).
    if np.isfinite(res).any():
        fig, (ax, rx) = plt.subplots(2, 1, figsize=(6.5, 6.8), sharex=True,
                                     gridspec_kw={"height_ratios": [3, 1.3]})
    else:
        fig, ax = plt.subplots(figsize=(6.5, 5.2))
        rx = None
    inc, unrel = point_flags(co, fp, meta.get("quantity"))
    for phi, c in zip(phis, figstyle.colours(len(phis))):
        m = co["phi"] == phi
        above = co["branch"][m][0] == "above"
        o = np.argsort(co["x"][m])
        # Circles above φ_J, squares below; filled = reliable, open = unfinished, open
        # diamonds = unreliable (as in the other figures).
        marker = "o" if above else "s"
        x, y, ye = co["x"][m][o], co["y"][m][o], co["y_err"][m][o]
        r, im, um = res[m][o], inc[m][o], unrel[m][o]
        ax.plot(x, y, "-", color=c, lw=0.6, alpha=0.5)
        for sel, mk, face in ((~im & ~um, marker, c), (im, marker, "none"), (um, "D", "none")):
            if not sel.any():
                continue
            lab = f"φ = {phi:g} ({'above' if above else 'below'})" if face is c else None
            ax.errorbar(x[sel], y[sel], yerr=ye[sel], fmt=mk, mfc=face, color=c, ms=4,
                        capsize=2, lw=0.8, label=lab)
            if rx is not None:
                rx.errorbar(x[sel], r[sel], yerr=ye[sel] / y[sel], fmt=mk, mfc=face, color=c,
                            ms=4, capsize=1.5, lw=0.6)
    for br, ls in (("above", "-"), ("below", "--")):
        m = co["branch"] == br
        if m.sum() > 1:
            o = np.argsort(co["x"][m])
            ax.plot(co["x"][m][o], co["y_master"][m][o], ls, color="0.3", lw=1,
                    label=f"guide: polynomial fit ({br})")
    src = meta.get("params_source", "?")

    def pe(k, fmt):
        # value ± stat ± sys where the fit recorded both (tables before them: ± err).
        v = float(meta[k])
        if meta.get(k + "_stat") is not None and meta.get(k + "_sys") is not None:
            return (f"{v:{fmt}} ± {float(meta[k + '_stat']):{fmt}} (stat)"
                    f" ± {float(meta[k + '_sys']):{fmt}} (sys)")
        err = meta.get(k + "_err")
        return f"{v:{fmt}} ± {float(err):{fmt}}" if err else f"{v:{fmt}}"

    quality = float(meta["quality"])
    chi2 = meta.get("chi2_dof")
    chi2 = f", χ²/dof = {float(chi2):.1f}" if chi2 is not None and float(chi2) < 1e300 else ""
    # As the CLI: S is undefined (inf in the table) when no curve overlaps another of its branch.
    s_text = f"S = {quality:.3f}" if np.isfinite(quality) else "S undefined (no curves overlap)"
    how = src if src == "fit" else "the thesis' values, not fitted" if src == "default" else src
    title = (f"φ_J = {pe('phi_j', '.4f')}\nΔ = {pe('delta', '.2f')}\n"
             f"q = {pe('q', '.3f')} ({how}); {s_text}{chi2}")
    quantity = {"sxy_e": "σᵉ_xy", "sxy_tot": "σ_xy", "sxy_v": "σᵛ_xy"}.get(
        meta.get("quantity", ""), meta.get("quantity", "σ"))
    ax.set(xscale="log", yscale="log", ylabel=f"|{quantity}| / |Δφ|^Δ [k]", title=title)
    ax.title.set_fontsize(8)
    ax.legend(fontsize=6, ncol=2, loc="upper left")
    figstyle.marker_legend(ax, {"incomplete": bool(inc.any()), "unreliable": bool(unrel.any())},
                           loc="center right")
    note = "" if rx is not None else (
        "\nno curve overlaps another of its branch: S undefined, no residuals"
        + ("\n(a collapse fit needs several densities on each side of φ_J)" if len(phis) < 6 else ""))
    # The base scene is in flow_points' metadata (`fmeta`), not in collapse's.
    text = (provenance(fp, fmeta or meta, fc) if fp is not None else "") + window(meta, src == "fit")
    if (text + note).strip():
        figstyle.annotate(ax, (text + note).strip("\n"), loc="lower right")
    xlabel = "rescaled shear rate γ̇ / |Δφ|^(Δ/q) [k/b]"
    if rx is None:
        ax.set_xlabel(xlabel)
    else:
        if np.isfinite(quality):
            rx.axhspan(-quality, quality, color="0.9", zorder=0, label="± S")
            rx.legend(fontsize=6, loc="lower right")
        rx.axhline(0, color="0.4", lw=0.6)
        rx.set(xscale="log", xlabel=xlabel, ylabel="ln y − other curves")
        rx.yaxis.label.set_fontsize(8)
    fig.tight_layout()
    fig.savefig(out / "collapse.png", dpi=120)
    plt.close(fig)


def window(meta, fitted=True):
    lo, hi = meta.get("min_rate", "none"), meta.get("max_rate", "none")
    if lo == "none" and hi == "none":
        return ""
    fmt = lambda v: "…" if v == "none" else figstyle.sci(float(v))  # noqa: E731
    # max_rate is exclusive since the fit's default window γ̇ < 10⁻² (rate_window metadata).
    upper = "below" if "rate_window" in meta else "to"
    return f"\n{'fitted' if fitted else 'rescaled'} γ̇: {fmt(lo)} {upper} {fmt(hi)}"


def fig_series(sa, out, tables, max_jobs=6):
    fig, ax = plt.subplots(figsize=(9, 4))
    su = unit(tables, "samples.parquet", "sxy_e") if (tables / "samples.parquet").is_file() else ""
    jobs = list(dict.fromkeys(sa["job"].tolist()))
    # Per phi the lowest rate (the slowest to lose its start-up transient) and, when there are
    # few densities, the fastest one too; of several seeds, the lowest.
    first = {}
    for j in jobs:
        m = sa["job"] == j
        key = (sa["phi"][m][0], sa["shear_rate"][m][0])
        seed = sa["seed"][m][0] if "seed" in sa else 0
        if key not in first or seed < first[key][1]:
            first[key] = (j, seed)
    phis = sorted({p for p, _ in first})[:max_jobs]
    chosen = []
    for phi, c in zip(phis, figstyle.colours(len(phis))):
        rates = sorted(r for p, r in first if p == phi)
        picks = [rates[0]] + ([rates[-1]] if len(phis) <= 3 and len(rates) > 1 else [])
        for k, rate in enumerate(picks):
            chosen.append((phi, rate, first[(phi, rate)][0], c, "-" if k == 0 else "--"))
    drawn = np.zeros(len(sa["job"]), bool)
    for phi, rate, j, c, ls in chosen:
        m = sa["job"] == j
        drawn |= m
        ax.plot(sa["strain"][m], np.abs(sa["sxy_e"][m]), ls, color=c, lw=0.7,
                label=f"φ = {phi:g}, γ̇ = {figstyle.sci(rate)} k/b")
        kept = sa["after_transient"][m]
        if (~kept).any() and kept.any():
            ax.axvline(sa["strain"][m][kept][0], color=c, ls=":", lw=0.8)
    who = figstyle.run_label(n=sa["n"][drawn] if "n" in sa else None)
    if "seed" in sa:
        seeds = np.unique(sa["seed"][drawn])
        who += (", " if who else "") + ("seed " if len(seeds) == 1 else "seeds ") + \
            ", ".join(str(int(x)) for x in seeds)
    ax.set(yscale="log", xlabel="strain γ", ylabel=f"|σᵉ_xy| [{su}]" if su else "|σᵉ_xy|")
    ax.set_title(f"elastic shear stress against strain ({who})\n"
                 "solid: lowest rate per φ, dashed: fastest; dotted: end of the dropped transient",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))  # beside: hides no series
    fig.tight_layout()
    fig.savefig(out / "series.png", dpi=120)
    plt.close(fig)


def fig_corr(cr, out):
    fig, ax = plt.subplots(figsize=(6, 4))
    for j in dict.fromkeys(cr["job"].tolist()):
        m = cr["job"] == j
        y, c = cr["y"][m], cr["c"][m]
        o = np.argsort(y)
        c0 = c[o][0] if c[o][0] != 0 else 1.0
        ax.plot(y[o], c[o] / c0, "-", lw=1,
                label=f"φ = {cr['phi'][m][0]:g}, γ̇ = {cr['shear_rate'][m][0]:g}")
    ax.axhline(0, color="gray", lw=0.5)
    ax.set(xlabel="y [r_s]", ylabel="C(y) / C(0)", title="velocity correlation C(y) = ⟨v_x(0) v_x(y)⟩")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "corr.png", dpi=120)
    plt.close(fig)


def fig_dv(dv, out):
    comps = list(dict.fromkeys(dv["component"].tolist()))
    fig, axes = plt.subplots(1, len(comps), figsize=(5 * len(comps), 4), squeeze=False)
    for ax, comp in zip(axes[0], comps):
        mc = dv["component"] == comp
        for j in dict.fromkeys(dv["job"][mc].tolist()):
            m = mc & (dv["job"] == j)
            rate = dv["shear_rate"][m][0]
            lo, hi = dv["bin_lo"][m], dv["bin_hi"][m]
            centre = 0.5 * (lo + hi)
            pdf = dv["pdf"][m]
            # In units of γ̇ (times r_s), so curves at different rates share an axis, as Fig. 2.6.
            x = centre / rate
            # Under/overflow rows have zero width or zero pdf; log axes need x > 0.
            ok = (pdf > 0) & (hi > lo) & (x > 0)
            ax.plot(x[ok], pdf[ok] * rate, "-", lw=1,
                    label=f"φ = {dv['phi'][m][0]:g}, γ̇ = {rate:g}")
        # The solver writes magnitudes (|Δv|, |Δv_x|, |Δv_y|); a signed fixture column is
        # drawn on a linear axis.
        if dv["bin_lo"][mc].min() >= 0:
            ax.set_xscale("log")
        label = "|Δv|" if comp == "abs" else f"|Δv_{comp}|"
        ax.set(yscale="log", xlabel=f"{label} / γ̇ [r_s]", ylabel="PDF × γ̇",
               title=f"Δv distribution ({comp})")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "dv_pdf.png", dpi=120)
    plt.close(fig)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("results_dir", type=Path)
    p.add_argument("--phi", type=float, default=0.87, help="phi of Fig. 2.3a (nearest)")
    p.add_argument("--rate", type=float, default=1e-4, help="shear rate of Fig. 2.3b (nearest)")
    args = p.parse_args(argv[1:])
    # A collected results folder (tables/ inside, figures/ beside), or a folder of tables
    # itself (docs/collapse/<size>/, written by `durian finite-size`): figures go into it.
    tables = args.results_dir / "tables"
    out = args.results_dir / "figures"
    if not tables.is_dir() and (args.results_dir / "flow_points.parquet").is_file():
        tables = out = args.results_dir
    out.mkdir(parents=True, exist_ok=True)
    fp, fmeta = load(tables, "flow_points.parquet")
    if fp is None or len(fp["phi"]) == 0:
        print(f"{tables}/flow_points.parquet missing or empty; run `durian collect` first",
              file=sys.stderr)
        return 1
    written = []
    # Each job's resolved box (lx, ly) for the labels; flow_points has none.
    fc, _ = load(tables, "flow_curves.parquet")
    co, meta = load(tables, "collapse.parquet")
    fig_stresses(fp, fmeta, tables, out, args.phi, args.rate, fc, meta)
    written.append("stresses.png")
    fig_flow_curves(fp, fmeta, tables, out, fc)
    written.append("flow_curves.png")
    if co is not None and len(co["x"]):
        fig_collapse(co, meta, out, fp, fc, fmeta)
        written.append("collapse.png")
    sa, _ = load(tables, "samples.parquet")
    if sa is not None and len(sa["strain"]):
        fig_series(sa, out, tables)
        written.append("series.png")
    cr, _ = load(tables, "corr.parquet")
    if cr is not None and len(cr["y"]):
        fig_corr(cr, out)
        written.append("corr.png")
    dv, _ = load(tables, "dv_hist.parquet")
    if dv is not None and len(dv["pdf"]):
        fig_dv(dv, out)
        written.append("dv_pdf.png")
    for w in written:
        print(out / w)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
