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
durian=${DURIAN:-./target/release/durian}
out=docs/collapse
mkdir -p "$out"
fitted=()
for sweep in collapse finite_size_L40 finite_size_L140; do
    dir=results/$sweep
    [[ -d $dir/jobs ]] || { echo "skip $sweep: no $dir/jobs (run: durian sweep run sweeps/$sweep.toml)"; continue; }
    echo "== $sweep"
    # How the fit moves with the fitted rate window (the main fit, last, leaves the tables).
    : > "$out/$sweep.windows.txt"
    for window in "--max-rate 1e-3" "--max-rate 3.2e-3" "--min-rate 3e-5" "--min-rate 1e-4" \
                  "--min-rate 1e-4 --max-rate 3.2e-3"; do
        # shellcheck disable=SC2086
        line=$("$durian" collect "sweeps/$sweep.toml" --fit --bootstrap 100 $window "$@" 2>&1 \
               | grep -A1 '^collapse' | tr '\n' ' ' || true)
        echo "$window: $line" | tee -a "$out/$sweep.windows.txt"
    done
    "$durian" collect "sweeps/$sweep.toml" --fit --bootstrap 200 "$@" > "$out/$sweep.fit.txt" 2>&1 || true
    grep -A1 '^collapse' "$out/$sweep.fit.txt" || true
    if ! python3 -c "import pyarrow.parquet as pq, sys; m = pq.read_schema(sys.argv[1]).metadata; sys.exit(m[b'params_source'] != b'fit')" "$dir/tables/collapse.parquet" 2>/dev/null; then
        echo "skip $sweep: no fitted collapse yet (too few finished jobs; see $out/$sweep.fit.txt)"
        continue
    fi
    python3 scripts/figures.py "$dir" > /dev/null
    mkdir -p "$out/$sweep"
    cp "$dir/tables/collapse.parquet" "$dir/tables/flow_points.parquet" "$out/$sweep/"
    cp "$dir/figures/collapse.png" "$out/$sweep/collapse.png"
    cp "$dir/figures/flow_curves.png" "$dir/figures/stresses.png" "$out/$sweep/"
    fitted+=("$dir")
done
if (( ${#fitted[@]} >= 2 )); then
    python3 scripts/finite_size.py "$out" "${fitted[@]}" | tee "$out/finite_size.txt"
fi
