"""Where cargo put the release binary: the target directory `cargo metadata` reports (it honours
CARGO_TARGET_DIR and build.target-dir), as scripts/cargo_target.sh does for the shell scripts."""
import json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def target_dir():
    try:
        out = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        sys.exit(f"{sys.argv[0]}: `cargo metadata` failed, so cargo's target directory is unknown: "
                 f"{getattr(e, 'stderr', '') or e}")
    return json.loads(out)["target_directory"]


def durian_binary():
    """The release durian in cargo's target directory (under CARGO_BUILD_TARGET's folder if set)."""
    triple = os.environ.get("CARGO_BUILD_TARGET")
    return os.path.join(target_dir(), *([triple] if triple else []), "release", "durian")
