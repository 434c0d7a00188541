#!/usr/bin/env python3
"""Draws the finite-size analysis that `durian finite-size` wrote: finite_size.png beside it.

Usage: python scripts/finite_size.py DIR     (DIR holds finite_size.parquet)

Left: each size's φ_J against L^(-1/ν) for 1/ν = 1.1 (the static-jamming shift exponent
2Ω, O'Hern et al., PRE 68, 011306 (2003)), with its statistical error (thick bars) and
stat ⊕ sys (thin bars), and the tool's two extrapolations: window by window (`window_scan`,
the one docs/collapse.md quotes, ± stat ± sys) and the GLS with the window systematics
correlated between sizes (`inv_nu_scan`, dashed); the thesis' φ_J = 0.8423 at L = 75 for
reference. Right: φ_J(∞) of both against the 1/ν of the scan, window by window with stat (thick)
and stat ⊕ sys (thin). All numbers come from the table: the fits are the tool's
(crates/collect/src/finite_size.rs), not this script's.
"""

import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

THESIS_PHI_J = 0.8423
SHOWN_INV_NU = 1.1


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(argv[1])
    t = pq.read_table(out / "finite_size.parquet").to_pydict()
    t = {k: np.asarray(v) for k, v in t.items()}
    size = t["kind"] == "size"
    scans = {kind: {float(v): i for v, i in zip(t["inv_nu"][t["kind"] == kind],
                                                np.flatnonzero(t["kind"] == kind))}
             for kind in ("window_scan", "inv_nu_scan")}
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    k = min(scans["inv_nu_scan"], key=lambda v: abs(v - SHOWN_INV_NU))
    L = t["l"][size]
    x = L ** -k
    stat, sys_ = t["phi_j_stat"][size], t["phi_j_sys"][size]
    a.errorbar(x, t["phi_j"][size], yerr=np.hypot(stat, sys_), fmt="none", color="C0", lw=0.8,
               capsize=4, label="± stat ⊕ sys (rate windows)")
    a.errorbar(x, t["phi_j"][size], yerr=stat, fmt="o", color="C0", lw=2.5, capsize=0,
               label="φ_J(L) ± stat")
    for xi, li in zip(x, L):
        a.annotate(f"L = {li:g}", (xi, t["phi_j"][size][list(L).index(li)]),
                   textcoords="offset points", xytext=(6, 6), fontsize=8)
    xs = np.linspace(0, x.max() * 1.1, 50)
    titles = []
    for kind, style, name in (("window_scan", "-", "window by window"),
                              ("inv_nu_scan", "--", "GLS, sys correlated")):
        if k not in scans[kind]:
            continue
        i = scans[kind][k]
        sys_inf = t["phi_inf_sys"][i] if "phi_inf_sys" in t else 0.0
        err = f"± {t['phi_inf_err'][i]:.4f}" + (f" ± {sys_inf:.4f}" if sys_inf > 0 else "")
        a.plot(xs, t["phi_inf"][i] + t["amplitude"][i] * xs, style, color="0.4",
               label=f"{name}: φ_J(∞) = {t['phi_inf'][i]:.4f} {err}")
        # null since 12-22; f64::MAX in tables written before
        c = t["chi2_dof"][i]
        dof = "undefined" if c is None or not c < 1e300 else f"{c:.2f}"
        titles.append(f"{name} χ²/dof {dof}")
    a.axhline(THESIS_PHI_J, ls=":", color="C3", label="thesis φ_J = 0.8423 (its fit at L = 75)")
    a.set(xlabel=f"L^(−1/ν), 1/ν = {k:g}  [r_s^(−1/ν)]", ylabel="φ_J",
          title="φ_J(L) = φ_J(∞) + a L^(−1/ν); " + "; ".join(titles))
    a.title.set_fontsize(8)
    a.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    a.legend(fontsize=7)
    for kind, dx, color, name in (("window_scan", -0.012, "0.2", "window by window ± stat (⊕ sys)"),
                                  ("inv_nu_scan", 0.012, "0.6", "GLS ± its error")):
        idx = np.array(sorted(scans[kind].values()))
        if idx.size == 0:
            continue
        nu = t["inv_nu"][idx] + dx
        err = t["phi_inf_err"][idx]
        if kind == "window_scan" and "phi_inf_sys" in t:
            b.errorbar(nu, t["phi_inf"][idx], yerr=np.hypot(err, t["phi_inf_sys"][idx]),
                       fmt="none", color=color, lw=0.8, capsize=3)
        b.errorbar(nu, t["phi_inf"][idx], yerr=err, fmt="s" if dx < 0 else "D", color=color,
                   capsize=0, lw=2, label=name)
    b.axhline(THESIS_PHI_J, ls=":", color="C3")
    b.set(xlabel="1/ν (fixed in the fit)", ylabel="φ_J(∞)",
          title="extrapolation against the assumed 1/ν")
    b.title.set_fontsize(9)
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "finite_size.png", dpi=120)
    print(out / "finite_size.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
