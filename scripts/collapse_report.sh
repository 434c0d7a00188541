#!/usr/bin/env bash
# The scaling analysis of docs/collapse.md from the collapse sweeps' results: a collapse fit per
# system size, the finite-size extrapolation of phi_J, the figures, and the small fitted tables
# copied under docs/collapse/ (the raw jobs stay in results/).
#
#   bash scripts/collapse_report.sh [--partial] [extra durian collect flags...]
#
# Sizes whose results folder does not exist are skipped. --partial fits what has finished
# (unfinished jobs are listed in each table's metadata and drawn as open markers).
set -euo pipefail
cd "$(dirname "$0")/.."
# $DURIAN, or the release binary in cargo's target directory (honours CARGO_TARGET_DIR).
if [[ -n ${DURIAN:-} ]]; then durian=$DURIAN; else source scripts/cargo_target.sh; require_durian; fi
out=docs/collapse
mkdir -p "$out"
fitted=()
for sweep in collapse finite_size_L40 finite_size_L140; do
    dir=results/$sweep
    [[ -d $dir/jobs ]] || { echo "skip $sweep: no $dir/jobs (run: durian sweep run sweeps/$sweep.toml)"; continue; }
    echo "== $sweep"
    # The fit repeats itself over the rate windows and the lowest-rate scan
    # (tables/collapse_fits.parquet); its summary quotes value ± stat ± sys.
    "$durian" collect "sweeps/$sweep.toml" --fit --bootstrap 200 "$@" > "$out/$sweep.fit.txt" 2>&1 || true
    grep -A3 '^collapse' "$out/$sweep.fit.txt" || true
    if ! python3 -c "import pyarrow.parquet as pq, sys; m = pq.read_schema(sys.argv[1]).metadata; sys.exit(m[b'params_source'] != b'fit')" "$dir/tables/collapse.parquet" 2>/dev/null; then
        echo "skip $sweep: no fitted collapse yet (too few finished jobs; see $out/$sweep.fit.txt)"
        continue
    fi
    python3 scripts/figures.py "$dir" > /dev/null
    mkdir -p "$out/$sweep"
    # flow_curves keeps each seed, so a later refit can resample realizations from docs/ alone.
    cp "$dir/tables/collapse.parquet" "$dir/tables/collapse_fits.parquet" \
       "$dir/tables/flow_points.parquet" "$dir/tables/flow_curves.parquet" "$out/$sweep/"
    cp "$dir/figures/collapse.png" "$out/$sweep/collapse.png"
    cp "$dir/figures/flow_curves.png" "$dir/figures/stresses.png" "$out/$sweep/"
    fitted+=("$out/$sweep")
done
if (( ${#fitted[@]} >= 2 )); then
    "$durian" finite-size "${fitted[@]}" --out "$out" --bootstrap 200 | tee "$out/finite_size.txt"
    python3 scripts/finite_size.py "$out"
fi
