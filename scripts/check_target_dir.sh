#!/usr/bin/env bash
# Checks that the scripts find the binary where cargo puts it (issue 30: CARGO_TARGET_DIR once
# broke both README commands after a whole build), without building anything: with
# CARGO_TARGET_DIR (and CARGO_BUILD_TARGET) pointing elsewhere, scripts/cargo_target.sh and
# scripts/cargo_target.py must name the binary there, and require_durian must refuse, naming
# that path, when nothing was built there. Run by scripts/test.sh; a second or two (cargo metadata).
set -euo pipefail
cd "$(dirname "$0")/.."
elsewhere=$(mktemp -d)
trap 'rm -rf "$elsewhere"' EXIT
fail() {
    echo "scripts/check_target_dir.sh: $*" >&2
    exit 1
}
for triple in "" x86_64-unknown-linux-gnu; do
    want=$elsewhere/${triple:+$triple/}release/durian
    got=$(CARGO_TARGET_DIR=$elsewhere CARGO_BUILD_TARGET=$triple bash -c 'source scripts/cargo_target.sh; echo "$durian"')
    [[ $got == "$want" ]] || fail "cargo_target.sh names $got, cargo builds $want"
    got=$(cd scripts && CARGO_TARGET_DIR=$elsewhere CARGO_BUILD_TARGET=$triple python3 -c 'from cargo_target import durian_binary; print(durian_binary())')
    [[ $got == "$want" ]] || fail "cargo_target.py names $got, cargo builds $want"
    if msg=$(CARGO_TARGET_DIR=$elsewhere CARGO_BUILD_TARGET=$triple bash -c 'source scripts/cargo_target.sh; require_durian' 2>&1); then
        fail "require_durian accepted a target directory with no binary in it"
    fi
    [[ $msg == *"no durian binary at $want"* ]] || fail "require_durian's refusal does not name $want: $msg"
done
echo "scripts/check_target_dir.sh: the scripts follow CARGO_TARGET_DIR and CARGO_BUILD_TARGET"
