#!/usr/bin/env python3
"""Draws the finite-size analysis that `durian finite-size` wrote: finite_size.png beside it.

Usage: python scripts/finite_size.py DIR     (DIR holds finite_size.parquet)

Left: each size's φ_J against L^(-1/ν) for 1/ν = 1.1 (the static-jamming shift exponent
2Ω, O'Hern et al., PRE 68, 011306 (2003)), with its statistical error (thick bars) and
stat ⊕ sys (thin bars), the tool's GLS line and φ_J(∞); the thesis' φ_J = 0.8423 at L = 75
for reference. Right: φ_J(∞) against the 1/ν of the scan. All numbers come from the table: the
fit itself is the tool's (crates/collect/src/finite_size.rs), not this script's.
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
    scan = t["kind"] != "size"
    ext = {float(k): i for k, i in zip(t["inv_nu"][scan], np.flatnonzero(scan))}
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    k = min(ext, key=lambda v: abs(v - SHOWN_INV_NU))
    i = ext[k]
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
    a.plot(xs, t["phi_inf"][i] + t["amplitude"][i] * xs, "-", color="0.4",
           label=f"GLS: φ_J(∞) = {t['phi_inf'][i]:.4f} ± {t['phi_inf_err'][i]:.4f}")
    a.axhline(THESIS_PHI_J, ls=":", color="C3", label="thesis φ_J = 0.8423 (its fit at L = 75)")
    dof = "undefined (two sizes)" if t["chi2_dof"][i] > 1e300 else f"{t['chi2_dof'][i]:.2f}"
    a.set(xlabel=f"L^(−1/ν), 1/ν = {k:g}  [r_s^(−1/ν)]", ylabel="φ_J",
          title=f"φ_J(L) = φ_J(∞) + a L^(−1/ν); χ²/dof {dof}")
    a.title.set_fontsize(9)
    a.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    a.legend(fontsize=7)
    b.errorbar(t["inv_nu"][scan], t["phi_inf"][scan], yerr=t["phi_inf_err"][scan], fmt="s",
               color="0.3", capsize=3)
    b.axhline(THESIS_PHI_J, ls=":", color="C3")
    b.set(xlabel="1/ν (fixed in the fit)", ylabel="φ_J(∞)",
          title="extrapolation against the assumed 1/ν")
    b.title.set_fontsize(9)
    fig.tight_layout()
    fig.savefig(out / "finite_size.png", dpi=120)
    print(out / "finite_size.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
