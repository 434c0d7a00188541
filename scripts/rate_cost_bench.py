#!/usr/bin/env python3
"""Wall time per unit strain against the shear rate, for several durian binaries and integrators.

Usage: scripts/rate_cost_bench.py OUT.png [--bin NAME=PATH:INTEGRATOR ...] [--phis 0.82,0.846,0.865]
       [--rates 1e-6,3.162e-6,1e-5,1e-4,1e-3] [--rounds 3] [--steps 10000]

Each variant is a binary and the integrator it runs (`auto` = the default rule, `euler`, `rkc`);
the default compares target/release/durian's forward Euler with its default (`auto`). Give an
older binary to show what a change bought, e.g.
    --bin old=/tmp/durian-old:euler --bin euler=target/release/durian:euler \\
    --bin auto=target/release/durian:auto

For each density one sheared start (N ~ 1000, box 75: 1.5 strain at 1e-3, then 0.05 at 1e-5)
is made with the first binary; from it every variant runs, at every rate, the strain forward
Euler covers in --steps steps (Δt = min(1, 1e-3/rate)). Variants and rates run interleaved for
--rounds rounds; the figure and table give the median of durian's own wall seconds (summary.json,
the stepping loop) per unit strain. The runs start from a state sheared at 1e-5, so at lower
rates they include the start of the relaxation to the slower flow: the cost of a steady state
can differ somewhat (the sweeps' own timings are the steady numbers). Run on a quiet machine.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from figstyle import OKABE_ITO, log_log  # noqa: E402
from cargo_target import durian_binary  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "scenes", "phi087.toml")


def arg(name, default):
    if name in sys.argv:
        return sys.argv[sys.argv.index(name) + 1]
    return default


def run(binary, out, sets):
    cmd = [binary, "run", SCENE, "--out", out, "--quiet", "--restart"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main():
    if len(sys.argv) < 2 or sys.argv[1].startswith("-"):
        sys.exit(__doc__)
    out_png = sys.argv[1]
    here = durian_binary()
    bins = [a for i, a in enumerate(sys.argv) if i > 0 and sys.argv[i - 1] == "--bin"]
    if not bins:
        bins = [f"euler={here}:euler", f"auto={here}:auto"]
    variants = []
    for b in bins:
        name, rest = b.split("=", 1)
        path, integ = rest.rsplit(":", 1)
        variants.append((name, os.path.abspath(path), integ))
    phis = [float(p) for p in arg("--phis", "0.82,0.846,0.865").split(",")]
    rates = [float(r) for r in arg("--rates", "1e-6,3.162e-6,1e-5,1e-4,1e-3").split(",")]
    rounds = int(arg("--rounds", "3"))
    steps = int(arg("--steps", "10000"))
    work = tempfile.mkdtemp(prefix="rate_cost_")
    cost = {}
    for phi in phis:
        start = os.path.join(work, f"start_{phi}")
        run(variants[0][1], start + "_a", [f"phi={phi}", "shear_rate=1e-3", "strain=1.5",
                                            "transient=0", 'integrator="euler"'])
        init = f'init={{file="{start}_a/final.json"}}'
        run(variants[0][1], start, [f"phi={phi}", init, "shear_rate=1e-5", "strain=0.05",
                                     "transient=0", "sample_strain=0.05", 'integrator="euler"'])
        init = f'init={{file="{start}/final.json"}}'
        for k in range(rounds):
            order = variants if k % 2 == 0 else variants[::-1]
            for rate in rates:
                dt = min(1.0, 1e-3 / rate)
                strain = steps * rate * dt
                for name, binary, integ in order:
                    s = run(binary, os.path.join(work, "r"), [
                        f"phi={phi}", init, f"shear_rate={rate}", f"strain={strain:.6g}",
                        f"sample_strain={strain / 4:.6g}", "transient=0",
                        f'integrator="{integ}"'])
                    cost.setdefault((phi, rate, name), []).append(s["wall_seconds"] / strain)
                    print(f"round {k + 1}/{rounds} phi {phi} rate {rate:g} {name}: "
                          f"{s['wall_seconds'] / strain:.3g} s/strain ({s['steps']} steps)",
                          file=sys.stderr)
    fig, axes = plt.subplots(1, len(phis), figsize=(4.2 * len(phis), 3.8), sharey=True)
    axes = axes if len(phis) > 1 else [axes]
    print("phi  rate  " + "  ".join(f"{n:>12}" for n, _, _ in variants) + "   (s per unit strain)")
    for ax, phi in zip(axes, phis):
        for v, (name, _, integ) in enumerate(variants):
            ys = [statistics.median(cost[(phi, r, name)]) for r in rates]
            ax.plot(rates, ys, "o-", color=OKABE_ITO[v % len(OKABE_ITO)], label=name if name == integ else f"{name} ({integ})")
        for r in rates:
            row = [statistics.median(cost[(phi, r, n)]) for n, _, _ in variants]
            ratio = row[0] / row[-1]
            print(f"{phi}  {r:g}  " + "  ".join(f"{c:12.4g}" for c in row)
                  + f"   first/last {ratio:.2f}x")
        log_log(ax)
        ax.set_xlabel(r"shear rate $\dot\gamma$ ($k/b$)")
        ax.set_title(rf"$\phi$ = {phi}, N $\approx$ 1000")
    axes[0].set_ylabel("wall time per unit strain (s)")
    axes[0].legend(title=f"median of {rounds} runs", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=150)
    print(f"-> {out_png}")


if __name__ == "__main__":
    main()
