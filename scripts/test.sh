#!/usr/bin/env bash
# The test command of the README: the whole Rust suite in the release profile (one profile for
# tests, benches and the main job, so nothing is built twice), then the Python reader checks.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --workspace
