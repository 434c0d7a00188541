#!/usr/bin/env bash
# The main job of the README: the quick sweep end to end, from nothing to Parquet tables and figures.
#   results/quick/jobs/*/        one folder per job (scene, checkpoint, series.parquet, ...)
#   results/quick/tables/        flow_curves.parquet, flow_points.parquet, samples.parquet, ...
#   results/quick/figures/*.png  stresses, flow curves, collapse
# Safe to interrupt and rerun: finished jobs are skipped, partial ones resume.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet -r scripts/requirements.txt
cargo build --release -p durian
./target/release/durian sweep run sweeps/quick.toml
./target/release/durian collect sweeps/quick.toml
python3 scripts/figures.py results/quick
echo "figures in results/quick/figures/"
