#!/usr/bin/env bash
# The test command of the README; installs the Python packages of scripts/requirements.txt.
# The SLURM job-array tests run against a real SLURM when one is up (.ci/run starts one with
# .ci/slurm/*.sh and sets DURIAN_REQUIRE_SLURM=1); elsewhere they are reported as ignored.
#  1. the whole Rust suite, in the release profile only (tests, benches and the main job share
#     one build: nothing is compiled twice);
#     then the golden scenes with the scalar fallbacks forced, which must hash the same;
#  2. the Python readers against a fabricated sweep with every table (left by the collect tests);
#  3. the quick sweep end to end in a scratch folder: sweep -> collect -> check -> figures.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
# cargo's target directory (honours CARGO_TARGET_DIR), asked before the build: $target_dir, $durian.
source scripts/cargo_target.sh
bash scripts/feature_check.sh || true
# The scripts must follow cargo to its target directory (CARGO_TARGET_DIR, CARGO_BUILD_TARGET).
bash scripts/check_target_dir.sh
cargo test --release --workspace
require_durian
# The wide (AVX/AVX2) kernels and their scalar fallbacks must give the same bits: the golden
# scenes hashed with every fallback forced (DURIAN_SCALAR=1) against the default path.
if ! diff <(bash scripts/golden.sh "$durian") <(DURIAN_SCALAR=1 bash scripts/golden.sh "$durian"); then
    echo "scripts/test.sh: the scalar fallbacks (DURIAN_SCALAR=1) differ from the wide kernels" >&2
    exit 1
fi
# pandas and polars were installed above: their reads of every table (with units) must run.
export DURIAN_REQUIRE_READERS=1
# The SLURM tests are #[ignore]d (listed as ignored, never passed silently); run them for real
# when SLURM answers, and require them in CI.
if [ "${DURIAN_REQUIRE_SLURM:-0}" = 1 ] || sinfo -h >/dev/null 2>&1; then
    cargo test --release -p durian --test sweep_slurm -- --ignored
else
    echo "scripts/test.sh: no SLURM answers; the 2 SLURM tests stayed ignored (.ci/run runs them)"
fi
# The collect tests write it under CARGO_TARGET_TMPDIR, which is <target dir>/tmp.
fixture=$target_dir/tmp/collect-fixture/results/fixture
python3 scripts/check_tables.py "$fixture"
python3 scripts/figures.py "$fixture"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
"$durian" sweep run sweeps/quick.toml --results "$scratch" --progress never
"$durian" collect sweeps/quick.toml --results "$scratch"
python3 scripts/check_tables.py "$scratch/quick"
python3 scripts/figures.py "$scratch/quick"
ls "$scratch/quick/figures"
echo "scripts/test.sh: Rust suite, Python table checks and the quick sweep pipeline passed"
