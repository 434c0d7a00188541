#!/usr/bin/env bash
# The main job of the README: the quick sweep end to end, from nothing to Parquet tables and figures.
#   results/quick/jobs/*/        one folder per job (scene, checkpoint, series.parquet, ...)
#   results/quick/tables/        flow_curves.parquet, flow_points.parquet, samples.parquet, ...
#   results/quick/figures/*.png  stresses, flow curves, collapse
# Safe to interrupt and rerun: finished jobs are skipped, partial ones resume.
#   bash scripts/quick.sh [RESULTS]   # RESULTS instead of results/ (then RESULTS/quick/...)
set -euo pipefail
cd "$(dirname "$0")/.."
results=${1:-results}
python3 -m pip install --quiet -r scripts/requirements.txt
# cargo's target directory (honours CARGO_TARGET_DIR), asked before the build: $durian.
source scripts/cargo_target.sh
cargo build --release -p durian
require_durian
"$durian" sweep run sweeps/quick.toml --results "$results"
"$durian" collect sweeps/quick.toml --results "$results"
python3 scripts/figures.py "$results/quick"
echo "figures in $results/quick/figures/"
