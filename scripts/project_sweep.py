#!/usr/bin/env python3
"""Project a sweep's wall time from measured per-step costs.

Usage: scripts/project_sweep.py SWEEP.toml COSTS.txt [CORES]

COSTS.txt is the output of scripts/step_costs.sh (phi, rate, dt, us/step, ...). Steps per job
come from `durian sweep plan`; a job's cost per step is interpolated geometrically in log(rate)
between the measured decades at its density (the nearest measured density when its own is
missing). Jobs are packed longest first onto CORES workers (default 2), as a sweep run does
with one job per thread.
"""

import math
import re
import subprocess
import sys

from cargo_target import durian_binary


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    sweep, costs = sys.argv[1], sys.argv[2]
    cores = int(sys.argv[3]) if len(sys.argv) > 3 else 2
    cost = {}
    for line in open(costs):
        p, g, _dt, us, *_ = line.split()
        cost[(float(p), float(g))] = float(us)
    phis = sorted({p for p, _ in cost})
    durian = durian_binary()
    plan = subprocess.run([str(durian), "sweep", "plan", sweep], capture_output=True, text=True, check=True)
    jobs = []
    for line in plan.stdout.splitlines():
        m = re.match(r"phi([\d.]+)_gd([\de.+-]+)\s+\S+\s+\d+\s+(\d+)", line)
        if not m:
            continue
        phi, g, steps = float(m.group(1)), float(m.group(2)), int(m.group(3))
        p = min(phis, key=lambda q: abs(q - phi))
        rates = sorted(r for q, r in cost if q == p)
        lg = math.log10(g)
        lo = max([r for r in rates if math.log10(r) <= lg + 1e-9], default=rates[0])
        hi = min([r for r in rates if math.log10(r) >= lg - 1e-9], default=rates[-1])
        f = 0.0 if hi == lo else (lg - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
        us = cost[(p, lo)] ** (1 - f) * cost[(p, hi)] ** f
        jobs.append((steps * us * 1e-6, phi, g, steps))
    if not jobs:
        sys.exit("no jobs parsed from `durian sweep plan` (grids over phi and shear_rate only)")
    jobs.sort(reverse=True)
    load = [0.0] * cores
    for j in jobs:
        load[load.index(min(load))] += j[0]
    total = sum(j[0] for j in jobs)
    print(f"{len(jobs)} jobs, {sum(j[3] for j in jobs)} steps: {total / 3600:.2f} CPU hours, "
          f"{max(load) / 3600:.2f} h on {cores} cores; largest job {jobs[0][0] / 60:.0f} min "
          f"(phi {jobs[0][1]:g}, rate {jobs[0][2]:g})")


if __name__ == "__main__":
    main()
