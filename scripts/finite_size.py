#!/usr/bin/env python3
"""Finite-size analysis of the jamming point from collapse fits at several system sizes.

Usage: python scripts/finite_size.py OUT_DIR RESULTS_DIR... [--inv-nu 1.1]

Each RESULTS_DIR is one collected sweep at one box size (`durian collect DIR --fit`, e.g.
results/collapse for L = 75 and results/finite_size_L40, results/finite_size_L140), whose
tables/collapse.parquet carries the fitted φ_J, Δ, q with bootstrap errors and the quality S in
its metadata. Writes OUT_DIR/finite_size.csv (one row per size) and OUT_DIR/finite_size.png
(φ_J against L^(-1/ν) with the extrapolation, and Δ, q, S against L), and prints the fit of

    φ_J(L) = φ_J(∞) + a · L^(-1/ν)

by weighted least squares in (φ_J(∞), a) at fixed 1/ν (default 1.1: the shift exponent
Ω = 0.55 of O'Hern et al., PRE 68, 011306 (2003), φ_J(N) − φ_J(∞) ∝ N^(-Ω), with N ∝ L² in 2D).
With two sizes the line goes through both points and its error comes from theirs alone; with
three or more the reduced χ² says whether the form fits.
"""

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

import figstyle  # noqa: E402

THESIS_PHI_J = 0.8423


def one_size(results_dir):
    tables = results_dir / "tables"
    co = pq.read_table(tables / "collapse.parquet")
    meta = {k.decode(): v.decode() for k, v in (co.schema.metadata or {}).items()}
    if meta.get("params_source") != "fit":
        raise SystemExit(f"{tables}/collapse.parquet holds no fit: run `durian collect "
                         f"{results_dir} --fit` first")
    fp = pq.read_table(tables / "flow_points.parquet").to_pydict()
    base = figstyle.base_scene(meta)
    box = fp["box_size"][0] if "box_size" in fp else base.get("box_size")
    rates = np.array(co.column("shear_rate").to_pylist())
    row = {
        "results": str(results_dir),
        "box_size": float(box),
        "n_min": int(min(fp["n"])),
        "n_max": int(max(fp["n"])),
        "points": co.num_rows,
        "densities": len(set(co.column("phi").to_pylist())),
        "rate_min": float(rates.min()),
        "rate_max": float(rates.max()),
    }
    for k in ("phi_j", "delta", "q"):
        row[k] = float(meta[k])
        row[k + "_err"] = float(meta.get(k + "_err", "nan"))
    row["quality"] = float(meta["quality"])
    row["bootstrap"] = int(meta.get("bootstrap", "0"))
    return row


def extrapolate(L, phi, err, inv_nu):
    """Weighted least squares φ = φ∞ + a·L^(-1/ν); returns (φ∞, σ, a, σ_a, χ²/dof or nan)."""
    x = L ** (-inv_nu)
    w = 1.0 / err**2
    A = np.vstack([np.ones_like(x), x]).T
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    beta = cov @ (A.T @ (w * phi))
    dof = len(L) - 2
    chi2 = float(np.sum(w * (phi - A @ beta) ** 2))
    return beta[0], np.sqrt(cov[0, 0]), beta[1], np.sqrt(cov[1, 1]), (
        chi2 / dof if dof > 0 else float("nan"))


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out_dir", type=Path)
    p.add_argument("results", type=Path, nargs="+")
    p.add_argument("--inv-nu", type=float, default=1.1,
                   help="1/ν of the shift φ_J(L) − φ_J(∞) ∝ L^(-1/ν) (default 1.1)")
    args = p.parse_args(argv[1:])
    rows = sorted((one_size(d) for d in args.results), key=lambda r: r["box_size"])
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with open(args.out_dir / "finite_size.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    L = np.array([r["box_size"] for r in rows])
    phi = np.array([r["phi_j"] for r in rows])
    err = np.array([r["phi_j_err"] for r in rows])
    print(" L      N          phi_J              Delta          q              S")
    for r in rows:
        print(f"{r['box_size']:5g}  {r['n_min']}-{r['n_max']}  {r['phi_j']:.4f} ± "
              f"{r['phi_j_err']:.4f}  {r['delta']:.3f} ± {r['delta_err']:.3f}  "
              f"{r['q']:.3f} ± {r['q_err']:.3f}  {r['quality']:.4f}")
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.errorbar(L ** (-args.inv_nu), phi, yerr=err, fmt="o", color=figstyle.OKABE_ITO[0],
               capsize=3, label="collapse fit per size (bootstrap 1σ)")
    for Li, yi in zip(L, phi):
        a.annotate(f"L = {Li:g}", (Li ** (-args.inv_nu), yi), textcoords="offset points",
                   xytext=(6, 4), fontsize=7)
    a.axhline(THESIS_PHI_J, color="0.4", ls="--", lw=1, label=f"thesis φ_J = {THESIS_PHI_J}")
    if len(L) >= 2 and np.all(err > 0):
        inf, inf_err, slope, slope_err, chi2 = extrapolate(L, phi, err, args.inv_nu)
        xs = np.linspace(0, (L.min()) ** (-args.inv_nu) * 1.1, 50)
        a.plot(xs, inf + slope * xs, "-", color=figstyle.OKABE_ITO[1], lw=1,
               label=f"φ_J(∞) = {inf:.4f} ± {inf_err:.4f}")
        a.errorbar([0], [inf], yerr=[inf_err], fmt="s", color=figstyle.OKABE_ITO[1], capsize=3)
        dev = (inf - THESIS_PHI_J) / inf_err
        print(f"phi_J(inf) = {inf:.4f} ± {inf_err:.4f} (a = {slope:.3g} ± {slope_err:.2g}, "
              f"1/nu = {args.inv_nu:g} fixed, chi2/dof = {chi2:.2f}); "
              f"{dev:+.1f} sigma from the thesis' {THESIS_PHI_J}")
    a.set(xlabel=f"L^(-1/ν), 1/ν = {args.inv_nu:g}  [r_s^(-1/ν)]", ylabel="fitted φ_J",
          title="jamming point against system size")
    a.legend(fontsize=7)
    for key, lab, c in (("delta", "Δ", 0), ("q", "q", 2)):
        vals = np.array([r[key] for r in rows])
        errs = np.array([r[key + "_err"] for r in rows])
        b.errorbar(L, vals, yerr=errs, fmt="o-", color=figstyle.OKABE_ITO[c], capsize=3,
                   label=lab)
    b2 = b.twinx()
    b2.plot(L, [r["quality"] for r in rows], "s:", color=figstyle.OKABE_ITO[3],
            label="collapse quality S")
    b2.set_ylabel("S (rms distance in ln σ)")
    b.set(xlabel="box size L [r_s]", ylabel="exponent", title="exponents and quality")
    h1, l1 = b.get_legend_handles_labels()
    h2, l2 = b2.get_legend_handles_labels()
    b.legend(h1 + h2, l1 + l2, fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out_dir / "finite_size.png", dpi=130)
    print(args.out_dir / "finite_size.csv")
    print(args.out_dir / "finite_size.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
