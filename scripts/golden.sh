#!/usr/bin/env bash
# Bit-identity check for changes that must not move a single bit: runs a fixed set of short
# scenes (every integrator, solver and dissipation, C(y), Δv, snapshots) with the given
# binary and prints one SHA-256 per output file. Compare two binaries with
#   diff <(scripts/golden.sh OLD_BIN) <(scripts/golden.sh NEW_BIN)
# Resume is covered by the test suite. A few seconds on one core. Wall-clock fields (summary/status/log) are left out.
set -euo pipefail
bin=$(realpath "${1:?usage: scripts/golden.sh DURIAN_BINARY}")
here=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
base="$here/scenes/phi087.toml"
common=(--set box_size=20 --set strain=0.3 --set shear_rate=1e-2)
run() {
    local name=$1
    shift
    "$bin" run "$base" "${common[@]}" "$@" --out "$name" > /dev/null 2>&1
}
run euler
run euler_low --set shear_rate=1e-4 --set strain=0.02
run rkc --set integrator='"rkc"' --set shear_rate=1e-4 --set strain=0.02
run implicit --set integrator='"implicit"' --set dt=0.5
run adaptive --set integrator='"adaptive_implicit"' --set shear_rate=1e-4 --set strain=0.01
run cg --set solver='"cg"' --set cg_tol=1e-10
run mean_field --set dissipation='"mean_field"'
run overlap --set dissipation='"overlap"'
run dense --set phi=0.95 --set corr_every=0.02 --set dv_every=0.02 --set snapshot_every=0.1
run big --set box_size=40 --set shear_rate=1e-4 --set strain=0.05
# JSON files are hashed by content (keys sorted, floats as Python's exact repr), so a change of
# layout alone (indentation, a final newline) is not a change of result; any number that moves
# by one bit still changes its hash. outputs.json records summary.json's hash, so it changes
# with the wall time.
# Parquet files are hashed by content too (scripts/golden_parquet.py): values as float64 bits,
# units, docs and metadata, but not the storage type of a count nor the writer's version and
# commit.
find . -type f ! -name 'summary.json' ! -name 'status.json' ! -name 'log' ! -name '*.lock' \
    ! -name 'lock' ! -name 'outputs.json' | sort | while read -r f; do
    case "$f" in
    *.json) h=$(python3 -c 'import json,sys; print(json.dumps(json.load(open(sys.argv[1])), sort_keys=True))' "$f" | sha256sum | cut -c1-16) ;;
    *.parquet) h=$(python3 "$here/scripts/golden_parquet.py" "$f") ;;
    *) h=$(sha256sum < "$f" | cut -c1-16) ;;
    esac
    printf '%s  %s\n' "$h" "$f"
done
