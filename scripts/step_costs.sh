#!/usr/bin/env bash
# Steady-state cost per step of default scenes along a sweep's grid (thesis box, N ~ 1000):
#
#   scripts/step_costs.sh [OUT_DIR] > costs.txt
#   python3 scripts/project_sweep.py sweeps/fig2_4.toml costs.txt
#
# For each density a 1.5-strain run at shear rate 1e-3 makes a sheared start; from it every
# decade of shear rate runs 500 and 3500 steps at the default time step, and the difference of
# their wall times gives the cost of 3000 steady steps. Prints: phi, rate, dt, us/step,
# factorizations and rank-one updates in those 3000 steps. Wall times: run on a quiet machine.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
# $DURIAN, or the release binary in cargo's target directory (honours CARGO_TARGET_DIR).
if [[ -n ${DURIAN:-} ]]; then B=$DURIAN; else source "$here/scripts/cargo_target.sh"; require_durian; B=$durian; fi
W=${1:-$here/results/step_costs}
S=$here/scenes/phi087.toml
mkdir -p "$W"
for phi in ${PHIS:-0.80 0.8424 0.87}; do
  "$B" run "$S" --set phi=$phi --set shear_rate=1e-3 --set strain=1.5 --set transient=0 \
    --out "$W/start_$phi" > /dev/null 2>&1
  for g in ${RATES:-1e-6 1e-5 1e-4 1e-3 1e-2 1e-1}; do
    dt=$(python3 -c "print(min(1.0, 1e-3/$g))")
    for n in 500 3500; do
      s=$(python3 -c "print($n*$g*$dt)")
      "$B" run "$S" --set phi=$phi --set "init={file=\"$W/start_$phi/final.json\"}" \
        --set shear_rate=$g --set strain=$s --set sample_strain=$s --set transient=0 \
        --out "$W/p${phi}_g${g}_$n" > /dev/null 2>&1
    done
    python3 - "$W/p${phi}_g${g}_500" "$W/p${phi}_g${g}_3500" $phi $g $dt <<'PY'
import json, sys
a, b = (json.load(open(f"{d}/summary.json")) for d in sys.argv[1:3])
us = 1e6 * (b["wall_seconds"] - a["wall_seconds"]) / (b["steps"] - a["steps"])
sa, sb = a["solver"], b["solver"]
print(sys.argv[3], sys.argv[4], sys.argv[5], round(us, 1), sb["factorizations"] - sa["factorizations"],
      sb.get("factor_updates", 0) - sa.get("factor_updates", 0))
PY
  done
done
