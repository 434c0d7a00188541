# Sourced by the scripts that run what cargo built: sets $target_dir to cargo's target directory
# (CARGO_TARGET_DIR, build.target-dir in a .cargo/config.toml, or ./target; cargo decides, so the
# scripts never guess) and $durian to the release binary in it. Exits with a message, before
# anything is built, when cargo or python3 cannot answer.
#   source scripts/cargo_target.sh             # then: cargo build ...; require_durian; "$durian" ...
manifest=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/Cargo.toml
if ! meta=$(cargo metadata --format-version 1 --no-deps --manifest-path "$manifest"); then
    echo "$0: \`cargo metadata\` failed (above), so cargo's target directory is unknown" >&2
    exit 1
fi
if ! target_dir=$(printf '%s' "$meta" | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])'); then
    echo "$0: could not read target_directory from \`cargo metadata\` (is python3 installed?)" >&2
    exit 1
fi
unset meta manifest
if [[ -z $target_dir ]]; then
    echo "$0: \`cargo metadata\` named no target directory" >&2
    exit 1
fi
if [[ -n ${CARGO_BUILD_TARGET:-} ]]; then
    # `--target`/CARGO_BUILD_TARGET puts the binaries one folder deeper.
    durian=$target_dir/$CARGO_BUILD_TARGET/release/durian
else
    durian=$target_dir/release/durian
fi
# After the build (or instead of it): the binary must be there.
require_durian() {
    if [[ ! -x $durian ]]; then
        echo "$0: no durian binary at $durian (cargo's target directory: $target_dir). Build it with" \
             "\`cargo build --release -p durian\`; if a .cargo/config.toml sets build.target, set" \
             "CARGO_BUILD_TARGET to the same triple" >&2
        exit 1
    fi
}
