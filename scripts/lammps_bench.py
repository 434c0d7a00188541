#!/usr/bin/env python3
"""Side-by-side cost per step: durian (mean-field and full Durian model) vs LAMMPS.

What it measures
  From ONE configuration (default: a sheared N = 1046 state at phi = 0.865, made first) every variant
  runs `--steps` forward-Euler steps at dt = 0.1, shear rate 1e-3 (k = b = 1, radii 1 and 1.4):
    durian MF  skin s   durian, dissipation = "mean_field" (v = v_affine + F/b), skin s
    LAMMPS MF  skin s   the same model in LAMMPS, neighbour skin s
    durian full dt      durian's full model (drag b dv between touching bubbles, a sparse
                        solve per step), dt = 0.1 and 1; reference rows only, no LAMMPS analogue.
  The variants run interleaved (A B C ... then reversed ... ) for `--pairs` rounds; the table
  gives the median and min-max of us/step over rounds, and the median over rounds of the
  per-round ratio to durian MF at its default skin 0.6 (LAMMPS/durian < 1: LAMMPS faster).
  "best/best" is the per-round ratio of the fastest LAMMPS skin to the fastest durian skin.
  "ns/pair" is the force stage per pair: durian's contact stage over the Verlet pairs of the
  start configuration, LAMMPS's Pair time over its neighbour count ("Total # of neighbors").
  durian time = its own us_per_step (summary.json: stepping loop); "proc" = whole process
  wall / steps (start-up, reading the init file, writing output). LAMMPS time = its "Loop time"
  of `run N` (setup excluded); "proc" = instance creation + read_data + run, / steps.

Conversion (same physics, x and y swapped)
  durian shears along y with the gradient along x (v = (0, gd x); the image at x + Lx is shifted
  by `offset` in y). LAMMPS: flow along x, gradient along y, so LAMMPS (X, Y) = durian (y, x),
  (LX, LY) = (ly, lx), and the triclinic tilt xy = offset (the image at Y + LY sits at X + xy;
  shifted by -LX into [-LX/2, LX/2]). `fix deform xy erate gd remap x flip yes` is the
  Lees-Edwards shear; remap x adds the affine displacement gd dt Y after the force step, which
  differs from durian's forward Euler (affine term at the old x) only by O(gd dt^2 F).
  Force: pair harmonic/cut has E = k (rc - r)^2, F = 2 k (rc - r), so k = 1/2 and rc = r_i + r_j
  (one atom type per radius) gives F = delta exactly. Overdamped Euler: fix brownian with
  `rng none` computes x += dt F / gamma_t exactly (the temperature must be > 0 but is unused
  without noise); gamma_t = b = 1. `--check` verifies one step from the same state against
  durian (at gd = 0 and at gd = 1e-3) and prints the largest displacement difference.

LAMMPS input (per skin; print the exact text with --print-input):
  units lj / dimension 2 / boundary p p p / atom_style atomic / read_data start.data
  pair_style harmonic/cut / pair_coeff I J 0.5 (r_I + r_J)
  neighbor SKIN bin / neigh_modify every 1 delay 0 check yes / timestep DT
  fix bd all brownian 1.0 12345 gamma_t 1.0 rng none
  fix def all deform 1 xy erate RATE remap x flip yes      (omitted at RATE = 0)
  run STEPS

Serial, one thread (OMP_NUM_THREADS=1, no -sf). LAMMPS: `pip install lammps mpich`, and
libmpi.so.12 must be findable (export LD_LIBRARY_PATH=$(python3 -c 'import sys;print(sys.prefix)')/lib;
the script also tries to preload it from there). Without the lammps module only durian rows run.

durian: the release binary in cargo's target directory (CARGO_TARGET_DIR is honoured), or the
binary DURIAN_BIN names.

Usage: python3 scripts/lammps_bench.py [--config FILE] [--steps N] [--pairs K]
       [--skins 0.3,0.6,1.0,1.5] [--check] [--print-input]
"""
import argparse, ctypes, glob, json, math, os, re, shutil, statistics, subprocess, sys, tempfile, time

from cargo_target import durian_binary

os.environ["OMP_NUM_THREADS"] = "1"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DURIAN = os.path.abspath(os.environ.get("DURIAN_BIN") or durian_binary())


def make_config(tmp):
    """A sheared start when no --config is given: phi = 0.865, box 75 (N = 1046), 1.5 strain at
    1e-3 from a random start with durian's default full model (about 30 s)."""
    out = os.path.join(tmp, "prep")
    subprocess.run([DURIAN, "run", os.path.join(ROOT, "scenes/phi087.toml"), "--set", "phi=0.865",
                    "--set", "strain=1.5", "--set", "transient=0", "--out", out, "--quiet"], check=True)
    return os.path.join(out, "final.json")

LMP_INPUT = """units lj
dimension 2
boundary p p p
atom_style atomic
read_data {data}
pair_style harmonic/cut
{pair_coeffs}
neighbor {skin} bin
neigh_modify every 1 delay 0 check yes
timestep {dt}
fix bd all brownian 1.0 12345 gamma_t 1.0 rng none
{deform}"""


def load_lammps():
    """The lammps module (preloading libmpi.so.12 if needed), or None and why."""
    dirs = os.environ.get("LD_LIBRARY_PATH", "").split(":") + [os.path.join(p, "lib") for p in (sys.prefix, sys.base_prefix)]
    for d in dirs:
        for so in glob.glob(os.path.join(d, "libmpi.so.12")) if d else []:
            try:
                ctypes.CDLL(so, mode=ctypes.RTLD_GLOBAL)
                break
            except OSError:
                pass
    try:
        import lammps
        lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"]).close()
        return lammps, ""
    except Exception as e:  # ImportError, or OSError from liblammps.so / libmpi
        return None, f"{type(e).__name__}: {e}"


def read_config(path):
    c = json.load(open(path))
    c["phi"] = sum(math.pi * r * r for r in c["r"]) / (c["lx"] * c["ly"])
    return c


def write_data(c, path):
    """LAMMPS data file with durian (x, y) -> LAMMPS (y, x); returns the pair_coeff lines."""
    radii = sorted(set(c["r"]))
    if len(radii) > 20:
        sys.exit("too many distinct radii for one atom type per radius")
    t = {r: i + 1 for i, r in enumerate(radii)}
    LX, LY, xy = c["ly"], c["lx"], c["offset"]
    if xy > LX / 2:
        xy -= LX
    with open(path, "w") as f:
        f.write(f"durian configuration, x<->y swapped\n\n{len(c['r'])} atoms\n{len(radii)} atom types\n\n"
                f"0 {LX!r} xlo xhi\n0 {LY!r} ylo yhi\n-0.5 0.5 zlo zhi\n{xy!r} 0 0 xy xz yz\n\nMasses\n\n")
        f.write("".join(f"{i + 1} 1.0\n" for i in range(len(radii))) + "\nAtoms # atomic\n\n")
        for i, (x, y, r) in enumerate(zip(c["x"], c["y"], c["r"])):
            f.write(f"{i + 1} {t[r]} {y!r} {x!r} 0.0\n")
    return "\n".join(f"pair_coeff {t[a]} {t[b]} 0.5 {a + b!r}" for a in radii for b in radii if t[a] <= t[b])


def lammps_input(data, pc, skin, dt, gd):
    deform = f"fix def all deform 1 xy erate {gd!r} remap x flip yes" if gd else ""
    return LMP_INPUT.format(data=data, pair_coeffs=pc, skin=skin, dt=dt, deform=deform)


def durian_run(tmp, c, tag, dissipation, dt, gd, steps, skin):
    scene = os.path.join(tmp, tag + ".toml")
    out = os.path.join(tmp, "out_" + tag)
    strain = (steps - 0.5) * gd * dt  # durian steps until the strain (or time) is reached
    run_len = f"strain = {strain!r}\nsample_strain = {min(strain, 2 / 300)!r}" if gd else f"duration = {(steps - 0.5) * dt!r}"
    with open(scene, "w") as f:
        f.write(f'phi = {c["phi"]!r}\nshear_rate = {gd!r}\n{run_len}\ndissipation = "{dissipation}"\n'
                f'integrator = "euler"\ndt = {dt!r}\nskin = {skin!r}\ninit = {{ file = "start.json" }}\n')
    t0 = time.perf_counter()
    p = subprocess.run([DURIAN, "run", scene, "--out", out, "--quiet", "--restart", "--checkpoint-wall", "1e9"],
                       cwd=tmp, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode:
        sys.exit(f"durian failed ({scene}):\n{p.stdout}{p.stderr}")
    s = json.load(open(os.path.join(out, "summary.json")))
    tm = s.get("timings", {})
    pairs = verlet_pairs(c, skin)
    return {"us": s["us_per_step"], "proc": 1e6 * wall / s["steps"], "steps": s["steps"], "out": out,
            "pair_ns": 1e9 * tm.get("contacts", 0.0) / s["steps"] / pairs if pairs else None,
            "note": f"rebuilds {tm.get('rebuilds', '?')}; " + " ".join(
                f"{k[:5]} {100 * v / s['wall_seconds']:.0f}%" for k, v in tm.items() if k != "rebuilds")}


_PAIRS = {}
PAIR_COUNT_MAX = 4000


def verlet_pairs(c, skin):
    """Pairs closer than r_i + r_j + skin in the start configuration (Lees-Edwards minimum
    image): durian's Verlet list at its first build, for a cost per pair. None above
    PAIR_COUNT_MAX bubbles: the count is all pairs in Python (about 1 s at N = 1000)."""
    if len(c["r"]) > PAIR_COUNT_MAX:
        return None
    key = (id(c), skin)
    if key not in _PAIRS:
        x, y, r, lx, ly, off = c["x"], c["y"], c["r"], c["lx"], c["ly"], c["offset"]
        n, count = len(r), 0
        for i in range(n):
            xi, yi, ri = x[i], y[i], r[i]
            for j in range(i + 1, n):
                dx, dy = x[j] - xi, y[j] - yi
                if dx > lx / 2:
                    dx, dy = dx - lx, dy - off
                elif dx < -lx / 2:
                    dx, dy = dx + lx, dy + off
                dy -= ly * round(dy / ly)
                rc = ri + r[j] + skin
                count += dx * dx + dy * dy < rc * rc
        _PAIRS[key] = count
    return _PAIRS[key]


def lammps_run(L, tmp, data, pc, dt, gd, steps, skin, keep=False):
    log = os.path.join(tmp, f"lmp_{skin}.log")
    t0 = time.perf_counter()
    lmp = L.lammps(cmdargs=["-log", log, "-screen", "none", "-nocite"])
    lmp.commands_string(lammps_input(data, pc, skin, dt, gd))
    lmp.command(f"run {steps}")
    wall = time.perf_counter() - t0
    res = {"proc": 1e6 * wall / steps, "steps": steps}
    if keep:
        res["x"] = list(lmp.gather_atoms("x", 1, 3))
        res["image"] = list(lmp.gather_atoms("image", 0, 3))  # unpacked ix iy iz
        res["box"] = lmp.extract_box()
    lmp.close()
    text = open(log).read()
    loop = float(re.findall(r"Loop time of (\S+) on", text)[-1])
    parts = dict(re.findall(r"^(Pair|Neigh|Comm|Modify|Output|Other)\s*\|.*?\|\s*([\d.]+)\s*$", text, re.M))
    builds = re.findall(r"Neighbor list builds = (\d+)", text)
    neighbors = re.findall(r"Total # of neighbors = (\d+)", text)
    res["us"] = 1e6 * loop / steps
    if neighbors and "Pair" in parts and int(neighbors[-1]):
        res["pair_ns"] = 1e9 * loop * float(parts["Pair"]) / 100 / steps / int(neighbors[-1])
    res["note"] = f"builds {builds[-1] if builds else '?'}; " + " ".join(
        f"{k[:5]} {v}%" for k, v in parts.items() if k in ("Pair", "Neigh", "Modify", "Comm"))
    return res


def check(L, tmp, c, data, pc, dt, skin):
    n, move0 = len(c["r"]), 0.0
    for gd in (0.0, 1e-3):
        d = durian_run(tmp, c, f"check{gd}", "mean_field", dt, gd, 1, skin)
        f = json.load(open(os.path.join(d["out"], "final.json")))
        assert f["r"] == c["r"], "durian reordered the bubbles"
        lm = lammps_run(L, tmp, data, pc, dt, gd, d["steps"], skin, keep=True)
        boxlo, boxhi, xy = lm["box"][0], lm["box"][1], lm["box"][2]
        LX, LY = boxhi[0] - boxlo[0], boxhi[1] - boxlo[1]
        worst, scale = 0.0, 0.0
        for i in range(n):
            # durian displacement, undoing its wrap (crossing x shifts y by the new offset)
            dx, dy = f["x"][i] - c["x"][i], f["y"][i] - c["y"][i]
            if abs(dx) > c["lx"] / 2:
                s = -1 if dx > 0 else 1
                dx += s * c["lx"]
                dy += s * f["offset"]
            dy -= c["ly"] * round(dy / c["ly"])
            ix, iy = lm["image"][3 * i], lm["image"][3 * i + 1]
            X = lm["x"][3 * i] + ix * LX + iy * xy
            Y = lm["x"][3 * i + 1] + iy * LY
            dX, dY = X - c["y"][i], Y - c["x"][i]
            dX -= LX * round(dX / LX)  # read_data may have remapped by a box length
            worst = max(worst, abs(dX - dy), abs(dY - dx))
            scale = max(scale, math.hypot(dx, dy))
        if gd == 0:
            move0, expect = scale, "~1e-14 (rounding of coordinates ~L)"
        else:  # LAMMPS's remap x adds gd*dt*Y at the moved Y, durian gd*dt*x at the old x
            expect = f"<= gd dt |dt F| = {gd * dt * move0:.1e} (affine term at new vs old position)"
        print(f"check gd={gd:g}: {d['steps']} step(s), max |displacement| {scale:.3e}, "
              f"max |LAMMPS - durian| {worst:.3e}   expected {expect}")


def summarize(vals):
    return statistics.median(vals), min(vals), max(vals)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="durian configuration JSON (final.json); default: made here")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--full-steps", type=int, default=None, help="steps of the full-model rows (default --steps)")
    ap.add_argument("--pairs", type=int, default=11)
    ap.add_argument("--skins", default="0.3,0.6,1.0,1.5")  # LAMMPS is still improving at 1.0
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--shear-rate", type=float, default=1e-3)
    ap.add_argument("--check", action="store_true", help="one-step displacement check, then exit")
    ap.add_argument("--print-input", action="store_true", help="print the LAMMPS input, then exit")
    ap.add_argument("--no-lammps", action="store_true")
    a = ap.parse_args()
    skins = [float(s) for s in a.skins.split(",")]
    tmp = tempfile.mkdtemp(prefix="lammps_bench_")
    try:
        a.config = a.config or make_config(tmp)
        c = read_config(a.config)
        shutil.copy(a.config, os.path.join(tmp, "start.json"))
        data = os.path.join(tmp, "start.data")
        pc = write_data(c, data)
        if a.print_input:
            for s in skins:
                print(f"# skin {s}\n{lammps_input('start.data', pc, s, a.dt, a.shear_rate)}\nrun {a.steps}\n")
            return
        L, why = (None, "--no-lammps") if a.no_lammps else load_lammps()
        if L is None:
            print(f"LAMMPS SKIPPED ({why}). Install: pip install lammps mpich; then\n"
                  f"  export LD_LIBRARY_PATH={os.path.join(sys.prefix, 'lib')}   (for libmpi.so.12)\n")
        print(f"config {a.config}: N = {len(c['r'])}, box {c['lx']:.4g} x {c['ly']:.4g}, phi = {c['phi']:.4f}, "
              f"dt = {a.dt}, shear rate = {a.shear_rate:g}, steps = {a.steps}, pairs = {a.pairs}, "
              f"load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        if a.check:
            if L is None:
                sys.exit("--check needs LAMMPS")
            check(L, tmp, c, data, pc, a.dt, 0.6)
            return
        fs = a.full_steps or a.steps
        variants = [(f"durian MF skin {s}", ("d", "mean_field", a.dt, a.steps, s)) for s in skins]
        if L is not None:
            variants += [(f"LAMMPS MF skin {s}", ("l", None, a.dt, a.steps, s)) for s in skins]
        variants += [(f"durian full dt={dt:g}", ("d", "durian", dt, fs, 0.6)) for dt in (0.1, 1.0)]
        res = {name: [] for name, _ in variants}
        for k in range(a.pairs):
            order = variants if k % 2 == 0 else variants[::-1]
            for name, (code, diss, dt, steps, skin) in order:
                if code == "d":
                    r = durian_run(tmp, c, "bench", diss, dt, a.shear_rate, steps, skin)
                else:
                    r = lammps_run(L, tmp, data, pc, dt, a.shear_rate, steps, skin)
                res[name].append(r)
            short = lambda n: n.replace("durian MF skin ", "dMF").replace("LAMMPS MF skin ", "L").replace("durian full dt=", "full")
            print(f"round {k + 1}/{a.pairs} us/step: " + " ".join(f"{short(n)} {res[n][-1]['us']:.1f}" for n, _ in variants), flush=True)
        ref = f"durian MF skin {0.6}" if 0.6 in skins else f"durian MF skin {skins[0]}"
        print(f"\nus/step over {a.pairs} interleaved rounds; ratio = per-round (row / {ref}), median")
        print(f"{'variant':22} {'median':>8} {'min-max':>15} {'proc':>7} {'ratio':>6} {'ns/pair':>7}  notes (last round)")
        for name, _ in variants:
            rs = res[name]
            med, lo, hi = summarize([r["us"] for r in rs])
            ratio = statistics.median(r["us"] / q["us"] for r, q in zip(rs, res[ref]))
            proc = statistics.median(r["proc"] for r in rs)
            per_pair = [r["pair_ns"] for r in rs if r.get("pair_ns")]
            pp = f"{statistics.median(per_pair):7.2f}" if per_pair else f"{'-':>7}"
            print(f"{name:22} {med:8.1f} {lo:7.1f}-{hi:<7.1f} {proc:7.1f} {ratio:6.2f} {pp}  {rs[-1]['note']}")
        print("ns/pair: durian, its contact stage per Verlet pair of the start configuration (pairs within\n"
              "r_i + r_j + skin; not counted above %d bubbles); LAMMPS, its Pair time per neighbour pair of\n"
              "its final list (half list)." % PAIR_COUNT_MAX)
        if L is not None:
            best = [min(res[f"LAMMPS MF skin {s}"][k]["us"] for s in skins) /
                    min(res[f"durian MF skin {s}"][k]["us"] for s in skins) for k in range(a.pairs)]
            m, lo, hi = summarize(best)
            print(f"best LAMMPS skin / best durian skin, per round: median {m:.2f} (min-max {lo:.2f}-{hi:.2f})")
        else:
            print("LAMMPS rows skipped (see above).")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
