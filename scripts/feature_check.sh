#!/usr/bin/env bash
# Do the main job's build (`cargo build --release -p durian`) and the test build (`cargo test
# --release --workspace`) give every shared crate the same features? Where they differ, cargo
# compiles that crate (and all above it) a second time for the tests. Prints the crates and exits
# 1 when they differ; a second and no build (`cargo tree` only). The pins that keep them equal
# are in crates/durian/Cargo.toml.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --locked --prefix none -f '{p} [{f}]' "$@" | sed 's/ (\*)$//' | sort -u; }
main=$(tree -p durian -e normal,build)
tests=$(tree --workspace -e normal,build,dev)
python3 - "$main" "$tests" <<'PY'
import collections, sys
def parse(text):
    d = collections.defaultdict(set)
    for line in text.splitlines():
        if line.strip():
            pkg, _, feats = line.rpartition(" [")
            d[pkg].add(feats.rstrip("]"))
    return d
main, tests = parse(sys.argv[1]), parse(sys.argv[2])
drift = sorted(p for p in main if main[p] != tests.get(p, set()))
if drift:
    print("scripts/feature_check.sh: the tests build these crates with other features than the main"
          " job (`cargo build --release -p durian`), so they and every crate above them compile twice;"
          " pin the tests' features in crates/durian/Cargo.toml:")
    for p in drift:
        print(f"  {p}: main job [{' | '.join(sorted(main[p]))}], tests [{' | '.join(sorted(tests.get(p, ())))}]")
    sys.exit(1)
print(f"scripts/feature_check.sh: the main job's {len(main)} crates have the tests' features")
PY
