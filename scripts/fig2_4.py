#!/usr/bin/env python3
"""Thesis Fig. 2.4 with elastic and total stress, its local slopes, and mean field against the
full Durian model, from the committed flow tables only.

Usage: python3 scripts/fig2_4.py [--durian T] [--mean-field T] [--out DIR]

  --durian      full-model flow points   (default docs/fig2_4/flow_points.parquet)
  --mean-field  mean-field flow points   (default docs/fig2_4_mean_field/flow_points.parquet)
  --out         figure folder            (default docs/figures)

Writes
  fig2_4.png                 (a) elastic |σᵉxy| and (b) total |σᵗᵒᵗxy| against γ̇ at the three
                             densities, with slope-½ and slope-1 (Newtonian) guides
  mean_field_vs_durian.png   σᵉxy of both models against γ̇ (filled = full model, open and
                             dashed = mean field), and below it σᵉ(mean field)/σᵉ(durian) at
                             the common rates; only when the mean-field table exists
and prints, as Markdown, the local log-log slopes d ln σ / d ln γ̇ between successive rates of
both stresses and the mean-field/full-model ratios (the tables in docs/physics.md).

Error bars are one standard error (block averaging, `durian collect`); where none shows it is
smaller than the marker. A slope between rates γ̇₁ < γ̇₂ is ln(σ₂/σ₁)/ln(γ̇₂/γ̇₁) with error
√((δσ₁/σ₁)² + (δσ₂/σ₂)²)/ln(γ̇₂/γ̇₁) (the two points are independent jobs); a ratio R = a/b has
δR = R·√((δa/a)² + (δb/b)²). A point is marked unreliable by its own quantity's flag, the
column `<quantity>_reliable` when the table has it, else the table-wide `reliable` (an error
bar of any of the 20 averaged quantities failed a length check) or `drifting`; an unfinished
job (`complete` false) is drawn open.
"""

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import figstyle  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
LABELS = {"sxy_e": "elastic σᵉxy", "sxy_tot": "total σᵗᵒᵗxy", "sxy_v": "viscous σᵛxy"}


def load(path):
    t = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    cols = {}
    for name in t.schema.names:
        col = t.column(name)
        cols[name] = (np.asarray(col.to_pylist()) if str(col.type) in ("string", "large_string")
                      else col.to_numpy(zero_copy_only=False))
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in t.schema}
    return cols, meta, units


def flags(fp, q):
    """(ok, incomplete, unreliable, source) of quantity q per row, by q's own flag if present."""
    n = len(fp["phi"])
    complete = np.asarray(fp.get("complete", np.ones(n, bool)), bool)
    own = f"{q}_reliable"
    if own in fp:
        reliable, source = np.asarray(fp[own], bool), own
    else:
        reliable = np.asarray(fp.get("reliable", np.ones(n, bool)), bool)
        reliable = reliable & ~np.asarray(fp.get("drifting", np.zeros(n, bool)), bool)
        source = "`reliable` (all 20 quantities) and `drifting`"
    inc = ~complete
    unrel = complete & ~reliable
    return ~(inc | unrel), inc, unrel, source


def curve(fp, q, phi):
    """Rows of one density sorted by rate: rate, mean, err, ok, incomplete, unreliable."""
    ok, inc, unrel, _ = flags(fp, q)
    m = np.isclose(fp["phi"], phi)
    o = np.argsort(fp["shear_rate"][m])
    return tuple(np.asarray(a)[m][o] for a in (fp["shear_rate"], fp[q], fp[q + "_err"], ok, inc,
                                               unrel))


def draw(ax, fp, q, phi, colour, label, open_style=False, ls="-"):
    """One flow curve: filled circles (or open squares for open_style), open circles for an
    unfinished job, open diamonds for unreliable points. Returns the kinds present."""
    r, s, e, ok, inc, unrel = curve(fp, q, phi)
    a = np.abs(s)
    lower = np.minimum(e, a * (1 - 1e-3))
    ax.plot(r, a, ls, color=colour, lw=1, alpha=0.7)
    marker = "s" if open_style else "o"
    face = "none" if open_style else colour
    for sel, mk, mf in ((ok, marker, face), (inc, "o", "none"), (unrel, "D", "none")):
        if sel.any():
            ax.errorbar(r[sel], a[sel], yerr=[lower[sel], e[sel]], fmt=mk, mfc=mf, color=colour,
                        ms=4.5 if mk != "D" else 4, capsize=2, lw=1, ls="none")
    ax.plot([], [], marker + ls, color=colour, mfc=face, ms=4.5, label=label)
    return {"incomplete": bool(inc.any()), "unreliable": bool(unrel.any()),
            "negative": bool((s < 0).any())}


def merge(*ds):
    return {k: any(d.get(k, False) for d in ds) for k in set().union(*ds)}


def kind_legend(ax, kinds, loc, filled_label="reliable"):
    from matplotlib.lines import Line2D

    h = [Line2D([], [], ls="none", marker="o", color="0.3", ms=5, label=filled_label)]
    if kinds.get("incomplete"):
        h.append(Line2D([], [], ls="none", marker="o", mfc="none", color="0.3", ms=5,
                        label="job unfinished (partial average)"))
    if kinds.get("unreliable"):
        h.append(Line2D([], [], ls="none", marker="D", mfc="none", color="0.3", ms=5,
                        label="unreliable error bar"))
    h.append(Line2D([], [], ls="none", label="bars: 1 s.e. (hidden: < marker)"))
    first = ax.get_legend()
    ax.legend(handles=h, loc=loc, fontsize=6.5, frameon=True)
    if first is not None:
        ax.add_artist(first)


def label_n(fp, phi):
    n = np.unique(fp["n"][np.isclose(fp["phi"], phi)])
    return f"N = {int(n[0])}" if len(n) == 1 else f"N = {int(n.min())}–{int(n.max())}"


def title_of(fp, meta):
    base = figstyle.base_scene(meta)
    return figstyle.run_label(n=fp["n"], box=base.get("box_size"), strain=base.get("strain"),
                              transient=base.get("transient"), seeds=fp.get("seeds"))


def fig_2_4(fp, meta, units, out):
    phis = np.unique(fp["phi"])
    cs = figstyle.colours(len(phis))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=True)
    su, ru = units.get("sxy_e", "k"), units.get("shear_rate", "k/b")
    rates = np.unique(fp["shear_rate"])
    rg = np.geomspace(rates.min(), rates.max(), 30)
    sources = []
    for ax, q, tag in zip(axes, ("sxy_e", "sxy_tot"), "ab"):
        kinds = {}
        for phi, c in zip(phis, cs):
            kinds = merge(kinds, draw(ax, fp, q, phi, c, f"φ = {phi:g} ({label_n(fp, phi)})"))
        # The slope-½ guide over the high-rate three decades, 2× above the fastest point.
        top = np.abs(fp[q][fp["shear_rate"] == rates.max()]).max()
        rh = rg[rg >= rates.max() * 1e-3 * (1 - 1e-9)]
        ax.plot(rh, 2 * top * (rh / rates.max()) ** 0.5, "--", color="0.35", lw=1.2,
                label="slope ½ (thesis' high-rate power law)")
        low = np.isclose(fp["phi"], phis.min()) & (fp["shear_rate"] == rates.min())
        lo = np.abs(fp[q][low]).max()
        rn = rg[rg <= rates.min() * 1e3]
        ax.plot(rn, 0.4 * lo * rn / rates.min(), ":", color="0.35", lw=1.2,
                label="slope 1 (Newtonian)")
        figstyle.log_log(ax)
        ax.set_xlabel(f"shear rate γ̇ [{ru}]")
        ax.set_ylabel(f"shear stress |σxy| [{su}]")
        ax.set_title(f"({tag}) {LABELS[q]} [{su}]", fontsize=10)
        ax.legend(fontsize=7, loc="upper left", title=f"|σxy| [{su}] against γ̇ [{ru}]",
                  title_fontsize=7)
        kind_legend(ax, kinds, "lower right")
        sources.append(flags(fp, q)[3])
        ax.grid(True, which="major", color="0.92", lw=0.6)
    axes[1].yaxis.set_tick_params(labelleft=True)
    src = (f"column {sources[0]}" if sources[0] == sources[1]
           else f"columns {sources[0]} (a), {sources[1]} (b)")
    fig.suptitle("thesis Fig. 2.4, full Durian model: " + title_of(fp, meta)
                 + f"\nopen diamonds: unreliable by {src}", fontsize=9)
    figstyle.save(fig, out / "fig2_4.png")
    plt.close(fig)


def slopes(fp, q, phi):
    r, s, e, ok, inc, unrel = curve(fp, q, phi)
    rows = []
    for i in range(len(r) - 1):
        d = np.log(r[i + 1] / r[i])
        k = np.log(s[i + 1] / s[i]) / d
        dk = np.hypot(e[i] / s[i], e[i + 1] / s[i + 1]) / d
        note = []
        if inc[i] or inc[i + 1]:
            note.append("unfinished job")
        if unrel[i] or unrel[i + 1]:
            note.append("unreliable")
        rows.append((r[i], r[i + 1], k, dk, ", ".join(note)))
    return rows


def slope_tables(fp, min_rate=1e-3, every=False):
    phis = np.unique(fp["phi"])
    lines = []
    head = "| γ̇ from → to [k/b] | " + " | ".join(
        f"φ = {p:g}: {q}" for p in phis for q in ("σᵉ", "σᵗᵒᵗ")) + " |"
    lines += [head, "|" + "---|" * (1 + 2 * len(phis))]
    per = {(p, q): slopes(fp, q, p) for p in phis for q in ("sxy_e", "sxy_tot")}
    pairs = [(a, b) for a, b, *_ in per[(phis[0], "sxy_e")]]
    for j, (a, b) in enumerate(pairs):
        if not every and a < min_rate * (1 - 1e-6):
            continue
        cells = []
        for p in phis:
            for q in ("sxy_e", "sxy_tot"):
                _, _, k, dk, note = per[(p, q)][j]
                mark = "" if not note else ("†" if "unfinished" in note else "*")
                cells.append(f"{k:.3f} ± {dk:.3f}{mark}")
        lines.append(f"| {figstyle.sci(a)} → {figstyle.sci(b)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def match(fa, fb, phi, q, qb=None):
    """Rows of fa and fb at phi with a common rate (relative 1e-3): rate, a, da, b, db, flags."""
    qb = qb or q
    ra, sa, ea, oka, *_ = curve(fa, q, phi)
    rb, sb, eb, okb, incb, _ = curve(fb, qb, phi)
    out = []
    for i, r in enumerate(ra):
        j = np.flatnonzero(np.isclose(rb, r, rtol=1e-3))
        if len(j):
            j = j[0]
            out.append((r, sa[i], ea[i], sb[j], eb[j], bool(oka[i]), bool(okb[j]),
                        bool(incb[j])))
    return out


def pm(m, e):
    """(1.411 ± 0.010)·10⁻³: mean and error on the mean's power of ten."""
    k = int(np.floor(np.log10(abs(m)))) if m != 0 else 0
    if k == 0:
        return f"{m:.3f} ± {e:.3f}"
    return f"({m / 10**k:.3f} ± {e / 10**k:.3f})·10{str(k).translate(figstyle.SUPERSCRIPT)}"


def ratio(a, da, b, db):
    R = a / b
    return R, abs(R) * np.hypot(da / a, db / b)


def fig_mf(fd, md, fm, mm, units, out):
    phis = np.unique(fd["phi"])
    cs = figstyle.colours(len(phis))
    fig, (ax, rx) = plt.subplots(2, 1, figsize=(7, 7.4), sharex=True,
                                 gridspec_kw={"height_ratios": [2.4, 1.3]})
    su, ru = units.get("sxy_e", "k"), units.get("shear_rate", "k/b")
    kinds = {}
    for phi, c in zip(phis, cs):
        kinds = merge(kinds, draw(ax, fd, "sxy_e", phi, c, f"φ = {phi:g}, full Durian"))
        if np.isclose(fm["phi"], phi).any():
            kinds = merge(kinds, draw(ax, fm, "sxy_e", phi, c, f"φ = {phi:g}, mean field",
                                      open_style=True, ls="--"))
    figstyle.log_log(ax)
    ax.set_ylabel(f"elastic shear stress |σᵉxy| [{su}]")
    ax.legend(fontsize=7, loc="upper left", ncol=1, title=f"σᵉxy [{su}] against γ̇ [{ru}]",
              title_fontsize=7)
    kind_legend(ax, kinds, "lower right", filled_label="reliable (filled: durian, open □: MF)")
    ax.grid(True, which="major", color="0.92", lw=0.6)
    nd = ", ".join(f"{p:g}: {label_n(fd, p)[4:]}" for p in phis)
    base = figstyle.base_scene(mm or md)
    ax.set_title("σᵉxy, mean-field against full Durian dissipation\n"
                 f"L = {base.get('box_size', 75):g} r_s, N at φ = {nd}; "
                 f"{base.get('strain', 20):g} strain (first {base.get('transient', 1.5):g} "
                 "dropped), 1 seed", fontsize=9)
    for k, (phi, c) in enumerate(zip(phis, cs)):
        rows = match(fm, fd, phi, "sxy_e")
        if not rows:
            continue
        r = np.array([x[0] for x in rows])
        R = np.array([ratio(x[1], x[2], x[3], x[4]) for x in rows])
        shift = 1 + 0.06 * (k - 1)  # side by side, so the bars do not hide each other
        good = np.array([x[5] and x[6] for x in rows])
        rx.plot(r * shift, R[:, 0], "-", color=c, lw=0.8, alpha=0.7)
        for sel, mf, mk in ((good, c, "o"), (~good, "none", "D")):
            if sel.any():
                rx.errorbar(r[sel] * shift, R[sel, 0], yerr=R[sel, 1], fmt=mk, mfc=mf, color=c,
                            ms=4, capsize=2, lw=1, ls="none")
    rx.axhline(1, color="0.3", lw=0.8)
    rx.set_xscale("log")
    rx.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: figstyle.sci(x)))
    rx.set_xlabel(f"shear rate γ̇ [{ru}]")
    rx.set_ylabel("σᵉxy(mean field) / σᵉxy(durian)", fontsize=8)
    rx.grid(True, which="major", color="0.92", lw=0.6)
    lo, hi = rx.get_ylim()
    rx.set_ylim(lo, max(hi, 1.0) + 0.22 * (max(hi, 1.0) - lo))
    rx.text(0.98, 0.96, "1 s.e. propagated; open ◇: either point unreliable or unfinished;\n"
            "densities offset ±6 % in γ̇ so the bars do not overlap", transform=rx.transAxes,
            fontsize=6.5, color="0.3", ha="right", va="top")
    figstyle.save(fig, out / "mean_field_vs_durian.png")
    plt.close(fig)


def ratio_table(fd, fm):
    """One row per (φ, common rate): both σᵉ, their ratio and its distance from 1 in s.e., and
    σᵉ(mean field)/σᵗᵒᵗ(durian)."""
    lines = ["| φ | γ̇ [k/b] | σᵉxy durian [k] | σᵉxy mean field [k] | σᵉ_MF/σᵉ_D | (R − 1)/δR "
             "| σᵉ_MF/σᵗᵒᵗ_D |", "|---|---|---|---|---|---|---|"]
    for p in np.unique(fd["phi"]):
        tot = {round(float(x[0]), 12): x for x in match(fm, fd, p, "sxy_e", "sxy_tot")}
        for r, a, da, b, db, oka, okb, incb in match(fm, fd, p, "sxy_e"):
            R, dR = ratio(a, da, b, db)
            t = tot[round(float(r), 12)]
            T, dT = ratio(t[1], t[2], t[3], t[4])
            mark = "" if (oka and okb) else ("†" if incb else "*")
            lines.append(f"| {p:g} | {figstyle.sci(r)} | {pm(b, db)} | {pm(a, da)} "
                         f"| {R:.3f} ± {dR:.3f}{mark} | {(R - 1) / dR:+.1f} | {T:.3f} ± {dT:.3f} |")
    return "\n".join(lines)


def rate_shift(fd, fm, phi, max_rate=1e-2):
    """The factor c for which σᵉ_MF(c·γ̇) best matches σᵉ_D(γ̇) (least squares in ln σ, the
    mean-field curve interpolated linearly in ln γ̇, full-model rates ≤ max_rate): an effective
    drag ratio if the two models differed only by their time unit. Returns c, the rms of
    ln σ_D − ln σ_MF(cγ̇), and the residuals."""
    rd, sd, *_ = curve(fd, "sxy_e", phi)
    rm, sm, *_ = curve(fm, "sxy_e", phi)
    lxm, lym = np.log(rm), np.log(np.abs(sm))
    best = None
    for lc in np.linspace(0, np.log(10), 1001):
        x = np.log(rd) + lc
        ok = (x >= lxm[0]) & (x <= lxm[-1]) & (rd <= max_rate * (1 + 1e-9))
        if ok.sum() < 4:
            continue
        res = np.log(np.abs(sd[ok])) - np.interp(x[ok], lxm, lym)
        rms = float(np.sqrt(np.mean(res**2)))
        if best is None or rms < best[1]:
            best = (float(np.exp(lc)), rms, res)
    return best


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--durian", type=Path, default=ROOT / "docs/fig2_4/flow_points.parquet")
    p.add_argument("--mean-field", type=Path,
                   default=ROOT / "docs/fig2_4_mean_field/flow_points.parquet")
    p.add_argument("--dt-check", type=Path,
                   default=ROOT / "docs/fig2_4_mean_field/dt_check_flow_points.parquet",
                   help="mean-field points at a smaller dt (sweeps/fig2_4_mean_field_dt.toml)")
    p.add_argument("--out", type=Path, default=ROOT / "docs/figures")
    p.add_argument("--all-slopes", action="store_true", help="slopes at every rate, not ≥ 10⁻³")
    a = p.parse_args(argv[1:])
    fd, md, ud = load(a.durian)
    fig_2_4(fd, md, ud, a.out)
    print(f"\nLocal slopes d ln σ / d ln γ̇ of {a.durian.relative_to(ROOT) if a.durian.is_relative_to(ROOT) else a.durian}"
          f" (* an end point unreliable by {flags(fd, 'sxy_e')[3]} / {flags(fd, 'sxy_tot')[3]},"
          " † an end point from an unfinished job):\n")
    print(slope_tables(fd, every=a.all_slopes))
    if a.mean_field.is_file():
        fm, mm, _ = load(a.mean_field)
        fig_mf(fd, md, fm, mm, ud, a.out)
        print(f"\nMean field / full model at common rates (z = (R − 1)/δR; * an end point "
              "unreliable, † the full-model job unfinished):\n")
        print(ratio_table(fd, fm))
        phis = np.unique(fm["phi"])
        print("\nMean-field local slopes of σᵉxy (d ln σ / d ln γ̇; * an end point unreliable):\n")
        print("| γ̇ from → to [k/b] | " + " | ".join(f"φ = {q:g}" for q in phis) + " |")
        print("|" + "---|" * (1 + len(phis)))
        per = [slopes(fm, "sxy_e", q) for q in phis]
        for j, (r1, r2, *_) in enumerate(per[0]):
            cells = [f"{x[j][2]:.3f} ± {x[j][3]:.3f}{'*' if x[j][4] else ''}" for x in per]
            print(f"| {figstyle.sci(r1)} → {figstyle.sci(r2)} | " + " | ".join(cells) + " |")
        print("\nRate shift: σᵉ_MF(c·γ̇) against σᵉ_D(γ̇), full-model γ̇ ≤ 10⁻² in the mean-field "
              "range:\n")
        for q in phis:
            c, rms, res = rate_shift(fd, fm, q)
            print(f"φ = {q:g}: c = {c:.2f}, rms of ln σ_D − ln σ_MF(cγ̇) = {rms:.3f} "
                  f"(residuals {np.array2string(res, precision=3)})")
        if a.dt_check.is_file():
            fc, _, _ = load(a.dt_check)
            print("\nMean-field time step: σᵉxy at dt = 0.05 (dt check) against the sweep's dt:\n")
            print("| φ | γ̇ [k/b] | sweep | dt = 0.05 | ratio |\n|---|---|---|---|---|")
            for phi in np.unique(fc["phi"]):
                for r, a_, da, b_, db, *_ in match(fc, fm, phi, "sxy_e"):
                    R, dR = ratio(a_, da, b_, db)
                    print(f"| {phi:g} | {figstyle.sci(r)} | {pm(b_, db)} | {pm(a_, da)} "
                          f"| {R:.4f} ± {dR:.4f} |")
        inc = ~np.asarray(fm.get("complete", np.ones(len(fm["phi"]), bool)), bool)
        if inc.any():
            print(f"\nmean-field table: {int(inc.sum())} unfinished job(s) (collect --partial)")
    else:
        print(f"\n{a.mean_field} missing: mean_field_vs_durian.png not drawn", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
