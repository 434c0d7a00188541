//! `durian collect` as a user meets it: after a real (tiny) sweep, on a plain folder, and on
//! bad input. The numbers themselves are tested in `crates/collect`; this checks the wiring
//! between `durian sweep run`'s output and `collect`'s data contract.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn durian() -> Command {
    Command::cargo_bin("durian").expect("binary built")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("durian-collect-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("sweeps")).unwrap();
    d
}

/// 2 densities × 2 rates of ~40 bubbles for 2 strain units: seconds, not minutes.
const TINY: &str = r#"description = "collect CLI test"
[base]
box_size = 14.0
strain = 2
transient = 0.5
seed = 3
[axes]
phi = [0.82, 0.87]
shear_rate = [1e-2, 3e-2]
"#;

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn collect_after_a_tiny_sweep_writes_every_table() {
    let d = tmp("sweep");
    let sweep = d.join("sweeps/tiny.toml");
    std::fs::write(&sweep, TINY).unwrap();
    let results = d.join("results");
    durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .assert()
        .success();
    let out = durian()
        .arg("collect")
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = stdout(&out);
    assert!(
        text.contains("4 job folders, 4 averaged, 0 skipped"),
        "{text}"
    );
    let tables = results.join("tiny/tables");
    for t in [
        "flow_curves.parquet",
        "flow_points.parquet",
        "samples.parquet",
        "check.json",
        "SCHEMA.md",
    ] {
        assert!(tables.join(t).is_file(), "{t} missing");
    }
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert_eq!(fc.num_rows(), 4);
    assert!(
        fc.bool("complete").unwrap().iter().all(|&c| c),
        "all jobs done"
    );
    // The solver's units reach the tables.
    assert_eq!(fc.column("sxy_e").unwrap().spec.unit, "k");
    let transient = fc.f64("transient").unwrap();
    assert!(
        transient.iter().all(|&t| t == 0.5),
        "scene transient used: {transient:?}"
    );
    // Shearing needs a positive elastic shear stress at φ = 0.87 (the yield-stress side).
    let (phi, sxy) = (fc.f64("phi").unwrap(), fc.f64("sxy_tot").unwrap());
    assert!(
        phi.iter().zip(sxy).all(|(&p, &s)| p < 0.85 || s > 0.0),
        "{sxy:?}"
    );

    // A killed collect leaves `.<table>.tmp-<pid>`; the next run removes it once its pid is
    // gone and it is older than the contract's TEMP_AGE, and keeps a live writer's (pid 1 is
    // always alive) and a fresh one whose pid is unknown here: on a cluster's shared file
    // system that pid may be a collect running on another node.
    let dead = std::process::Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait_with_output().unwrap();
    let stale = tables.join(format!(".flow_curves.parquet.tmp-{dead_pid}"));
    let other_node = tables.join(format!(".flow_points.parquet.tmp-{dead_pid}-1"));
    let live = tables.join(".samples.parquet.tmp-1");
    std::fs::write(&stale, b"torn").unwrap();
    std::fs::write(&other_node, b"being written elsewhere").unwrap();
    std::fs::write(&live, b"busy").unwrap();
    // Twice the contract's TEMP_AGE (600 s).
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(1200);
    for f in [&stale, &live] {
        std::fs::File::options()
            .write(true)
            .open(f)
            .unwrap()
            .set_modified(old)
            .unwrap();
    }

    // A results folder works as input too, and --transient overrides the scenes.
    let out = durian()
        .arg("collect")
        .arg(results.join("tiny"))
        .args(["--transient", "1.0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert!(fc.f64("transient").unwrap().iter().all(|&t| t == 1.0));
    assert!(!stale.exists(), "a dead collect's temporary file stays");
    assert!(live.exists(), "a live writer's temporary file was removed");
    assert!(
        other_node.exists(),
        "a fresh temporary file of an unknown pid (another node's writer) was removed"
    );
    assert!(
        stdout(&out).contains("removed 1 temporary file(s) a killed collect left"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn collect_fit_with_two_densities_warns_and_still_writes_tables() {
    let d = tmp("fit");
    let sweep = d.join("sweeps/tiny.toml");
    std::fs::write(&sweep, TINY).unwrap();
    let results = d.join("results");
    durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .assert()
        .success();
    let out = durian()
        .arg("collect")
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .args(["--fit", "--bootstrap", "5", "--max-rate", "inf"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout(&out).contains("needs at least 4 densities"),
        "{}",
        stdout(&out)
    );
    // By default only γ̇ < 10⁻² enters, and the warning says which window left nothing.
    let out = durian()
        .arg("collect")
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .args(["--fit", "--bootstrap", "5"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        stdout(&out)
            .contains("only 0 usable points for dissipation durian with 0 <= shear rate < 0.01"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn bad_collect_flags_exit_2_naming_the_flag_and_write_nothing() {
    let d = tmp("flags");
    let sweep = d.join("sweeps/small.toml");
    std::fs::write(&sweep, SMALL).unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    for (flag, value) in [
        ("--transient", "-1"),
        ("--transient", "nan"),
        ("--max-rate", "0"),
        ("--max-rate", "nan"),
        ("--min-rate", "-1e-3"),
    ] {
        let (code, text) = collect_out(&sweep, &results, &[&format!("{flag}={value}")]);
        assert_eq!(code, Some(2), "{flag}={value}: {text}");
        assert!(text.contains(flag), "{text}");
        assert!(!results.join("small/tables").exists(), "tables written");
    }
    let (code, text) = collect_out(&sweep, &results, &["--min-rate=1e-2", "--max-rate=1e-3"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("--min-rate 0.01 is above --max-rate 0.001"),
        "{text}"
    );
    assert!(!results.join("small/tables").exists(), "tables written");
    // A bad sweep file is input too.
    std::fs::write(&sweep, SMALL.replace("strain = 0.05", "strian = 0.05")).unwrap();
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("strian"), "{text}");
}

#[test]
fn collect_rejects_a_folder_without_jobs() {
    let d = tmp("bad");
    let out = durian().arg("collect").arg(&d).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a results folder"), "{err}");
    let out = durian()
        .arg("collect")
        .arg(Path::new("sweeps/does_not_exist.toml"))
        .arg("--results")
        .arg(&d)
        .output()
        .unwrap();
    assert!(!out.status.success());
}

/// Two densities of ~40 bubbles for 0.05 strain units: a fraction of a second.
const SMALL: &str = r#"[base]
n = 40
strain = 0.05
transient = 0.0
shear_rate = 1e-2
seed = 3
[axes]
phi = [0.86, 0.9]
"#;

fn run_sweep(sweep: &Path, results: &Path) {
    let out = durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(sweep)
        .arg("--results")
        .arg(results)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn collect_out(sweep: &Path, results: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let out = durian()
        .arg("collect")
        .arg(sweep)
        .arg("--results")
        .arg(results)
        .args(extra)
        .output()
        .unwrap();
    let text = format!("{}{}", stdout(&out), String::from_utf8_lossy(&out.stderr));
    (out.status.code(), text)
}

/// Issue 12, case 1: an edited sweep file is collected against its current plan.
#[test]
fn collect_follows_the_current_plan_of_an_edited_sweep_file() {
    let d = tmp("plan");
    let sweep = d.join("sweeps/small.toml");
    std::fs::write(&sweep, SMALL).unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(0), "{text}");

    // The strain changes: every job of the new plan is missing, the old ones are not its.
    std::fs::write(&sweep, SMALL.replace("strain = 0.05", "strain = 0.06")).unwrap();
    let before = std::fs::read(results.join("small/tables/flow_curves.parquet")).unwrap();
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("2 of the 2 jobs of the plan cannot be averaged"),
        "{text}"
    );
    assert!(
        text.contains("missing: never run") && text.contains("--partial"),
        "{text}"
    );
    let after = std::fs::read(results.join("small/tables/flow_curves.parquet")).unwrap();
    assert_eq!(before, after, "a refused collect writes nothing");

    // One more density: the two finished jobs are averaged with --partial, the new one listed.
    std::fs::write(&sweep, SMALL.replace("0.86, 0.9", "0.86, 0.88, 0.9")).unwrap();
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("phi0.88"), "{text}");
    let (code, text) = collect_out(&sweep, &results, &["--partial"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("2 averaged") && text.contains("phi0.88"),
        "{text}"
    );
    let fc = durian_collect::table::read_table(&results.join("small/tables/flow_curves.parquet"))
        .unwrap();
    assert_eq!(fc.num_rows(), 2);
    assert!(fc.metadata["plan_not_averaged"].contains("phi0.88"));

    // Back to two densities after running a third: the extra folder is ignored and counted.
    std::fs::write(&sweep, SMALL.replace("0.86, 0.9", "0.86, 0.88, 0.9")).unwrap();
    run_sweep(&sweep, &results);
    std::fs::write(&sweep, SMALL).unwrap();
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("1 job folder(s) not in this plan"), "{text}");
    assert!(text.contains("2 job folders, 2 averaged"), "{text}");
}

/// Tiny seeded generator for the bit-flip positions (no rand dependency in the tests).
fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    *state >> 33
}

/// Issue 12, case 4: a flipped bit in any output of a finished job (series, scene, summary,
/// final configuration, the extra tables, snapshots, and outputs.json itself) never reaches a
/// table unreported: collect names the job and the file, exits 1, and leaves the job out.
#[test]
fn flipped_bits_in_finished_outputs_are_reported_never_averaged() {
    let d = tmp("flip");
    let sweep = d.join("sweeps/small.toml");
    let with_extras = SMALL.replace(
        "seed = 3\n",
        "seed = 3\ncorr_every = 0.01\ndv_every = 0.01\nsnapshot_every = 0.025\n",
    );
    std::fs::write(&sweep, with_extras).unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    let jobs_dir = results.join("small/jobs");
    let mut jobs: Vec<PathBuf> = std::fs::read_dir(&jobs_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    jobs.sort();
    let job = &jobs[0];
    let name = job.file_name().unwrap().to_string_lossy().into_owned();
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(job.join("outputs.json")).unwrap()).unwrap();
    let mut files: Vec<String> = record["files"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    for kind in ["corr.parquet", "dv_hist.parquet", "snapshots/"] {
        assert!(
            files.iter().any(|f| f.starts_with(kind)),
            "{kind} not recorded: {files:?}"
        );
    }
    files.push("outputs.json".into());
    let mut rng = 12;
    for file in &files {
        let path = job.join(file);
        let original = std::fs::read(&path).unwrap();
        for _ in 0..3 {
            let mut b = original.clone();
            let bit = lcg(&mut rng) as usize % (8 * b.len());
            b[bit / 8] ^= 1 << (bit % 8);
            std::fs::write(&path, &b).unwrap();
            let (code, text) = collect_out(&sweep, &results, &[]);
            assert_eq!(code, Some(1), "{file} bit {bit}: {text}");
            assert!(
                text.contains(&format!("{name}: damaged")),
                "{file} bit {bit}: {text}"
            );
            let (code, text) = collect_out(&sweep, &results, &["--partial"]);
            assert_eq!(code, Some(1), "{file} bit {bit}: {text}");
            assert!(text.contains("1 averaged"), "{file} bit {bit}: {text}");
            for table in ["flow_curves.parquet", "samples.parquet", "corr.parquet"] {
                let t =
                    durian_collect::table::read_table(&results.join("small/tables").join(table))
                        .unwrap();
                assert!(
                    t.utf8("job").unwrap().iter().all(|j| j != &name),
                    "{file} bit {bit}: damaged job in {table}"
                );
            }
        }
        std::fs::write(&path, &original).unwrap();
    }
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(0), "restored: {text}");
    // A deleted series is damage too, and status shows it.
    std::fs::remove_file(job.join("series.parquet")).unwrap();
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("series.parquet: missing"), "{text}");
    let (_, text) = {
        let out = durian()
            .args(["sweep", "status"])
            .arg(&sweep)
            .arg("--results")
            .arg(&results)
            .output()
            .unwrap();
        (out.status.code(), stdout(&out))
    };
    assert!(text.contains("damaged"), "{text}");
}

/// Issue 12, case 3: an axis other than φ, γ̇, N and dissipation (here `dt`) is a column of
/// both flow tables, and its points are never merged as if they were seeds.
#[test]
fn every_swept_key_is_a_column_and_only_seeds_are_merged() {
    let d = tmp("axes");
    let sweep = d.join("sweeps/axes.toml");
    std::fs::write(
        &sweep,
        SMALL.replace(
            "phi = [0.86, 0.9]",
            "phi = [0.9]\ndt = [0.1, 0.05]\nseed = [1, 2]",
        ),
    )
    .unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(0), "{text}");
    let tables = results.join("axes/tables");
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert_eq!(fc.num_rows(), 4);
    assert_eq!(
        fc.f64("dt").unwrap(),
        &[0.05, 0.05, 0.1, 0.1],
        "sorted numerically"
    );
    assert_eq!(fc.u64("seed").unwrap(), &[1, 2, 1, 2]);
    assert_eq!(fc.column("dt").unwrap().spec.unit, "b/k");
    let fp = durian_collect::table::read_table(&tables.join("flow_points.parquet")).unwrap();
    assert_eq!(fp.num_rows(), 2, "one point per dt");
    assert_eq!(fp.f64("dt").unwrap(), &[0.05, 0.1]);
    assert_eq!(fp.u64("seeds").unwrap(), &[2, 2]);
    // Counts are integers (issue 12: readers see steps, contacts, rattlers as integers).
    let samples = durian_collect::table::read_table(&tables.join("samples.parquet")).unwrap();
    for c in ["step", "contacts", "rattlers", "solver_iterations"] {
        assert!(samples.u64(c).is_some(), "{c} is not uint64");
    }
    // units.parquet carries the unit for readers that drop field metadata (pandas, polars).
    let units = durian_collect::table::read_table(&tables.join("units.parquet")).unwrap();
    let (t, c, u) = (
        units.utf8("table").unwrap(),
        units.utf8("column").unwrap(),
        units.utf8("unit").unwrap(),
    );
    let unit_of = |table: &str, col: &str| {
        (0..t.len())
            .find(|&i| t[i] == table && c[i] == col)
            .map(|i| u[i].clone())
    };
    assert_eq!(unit_of("flow_points.parquet", "dt").as_deref(), Some("b/k"));
    assert_eq!(
        unit_of("flow_curves.parquet", "sxy_e").as_deref(),
        Some("k")
    );
}

/// Issue 12, case 5: the series columns, job states and default transient have one
/// definition (`durian-contract`) that the solver, the sweep runner and collect all use; the
/// scene's own default transient must agree with it.
#[test]
fn collect_declares_the_contract_the_writers_use() {
    assert_eq!(
        durian_core::Sample::COLUMNS,
        durian_collect::jobs::SERIES_COLUMNS
    );
    assert_eq!(
        durian_collect::jobs::DEFAULT_TRANSIENT,
        durian_core::Scene::default().transient
    );
    assert_eq!(
        durian_sweep::State::Done,
        durian_collect::jobs::JobState::Done,
        "one job-state type"
    );
    assert_eq!(durian_sweep::layout::SERIES_FILE, "series.parquet");
}

/// Every table names what made it: durian version and commit, the sweep file and its hashes,
/// the resolved base scene.
#[test]
fn tables_carry_their_provenance() {
    let d = tmp("prov");
    let sweep = d.join("sweeps/small.toml");
    std::fs::write(&sweep, SMALL).unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    for input in [sweep.clone(), results.join("small")] {
        let (code, text) = collect_out(&input, &results, &[]);
        assert_eq!(code, Some(0), "{text}");
        let fc =
            durian_collect::table::read_table(&results.join("small/tables/flow_curves.parquet"))
                .unwrap();
        let m = &fc.metadata;
        for key in [
            "durian.version",
            "durian.git_commit",
            "sweep.file",
            "sweep.file_sha256",
            "sweep.plan_sha256",
            "sweep.base_scene",
        ] {
            assert!(
                m.get(key).is_some_and(|v| !v.is_empty()),
                "{key} missing: {m:?}"
            );
        }
        assert_eq!(m["sweep.file_sha256"].len(), 64);
        let base: serde_json::Value = serde_json::from_str(&m["sweep.base_scene"]).unwrap();
        assert_eq!(base["strain"], 0.05, "{base}");
        assert_eq!(base["seed"], 3, "{base}");
    }
}

#[test]
fn finite_size_fits_each_size_and_extrapolates_from_the_committed_tables() {
    // The L = 40 and L = 75 collapse tables under docs/collapse/ (seed-merged flow points).
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/collapse");
    let out = tmp("finite-size");
    let run = durian()
        .arg("finite-size")
        .arg(docs.join("finite_size_L40"))
        .arg(docs.join("collapse/flow_points.parquet"))
        .arg("--out")
        .arg(&out)
        .arg("--bootstrap=20")
        .output()
        .unwrap();
    let text = stdout(&run);
    assert!(
        run.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // Both sizes by their base scenes' box_size, quoted value ± stat ± sys, and the honest
    // word on two sizes.
    assert!(
        text.contains("L =   40.0") && text.contains("L =   75.0"),
        "{text}"
    );
    assert!(text.contains("stat from merged errors only"), "{text}");
    assert!(text.contains("two sizes: the line is exact"), "{text}");
    let t = durian_collect::table::read_table(&out.join("finite_size.parquet")).unwrap();
    let kind = t.utf8("kind").unwrap();
    assert_eq!(kind.iter().filter(|k| *k == "size").count(), 2);
    assert_eq!(kind.iter().filter(|k| *k == "inv_nu_scan").count(), 7);
    let sys = t.f64("phi_j_sys").unwrap();
    assert!(sys[..2].iter().all(|&s| s > 0.0), "{sys:?}");
    // Each size's collapse table, as collect --fit writes it, under the out folder.
    for name in ["finite_size_L40", "collapse"] {
        let c =
            durian_collect::table::read_table(&out.join(name).join("collapse.parquet")).unwrap();
        assert_eq!(c.metadata["params_source"], "fit");
        assert!(c.metadata.contains_key("phi_j_sys"), "{name}");
        assert!(out.join(name).join("collapse_fits.parquet").is_file());
    }
    // `durian finite-size TABLES… --out OUT ARGS…` on tables under docs/collapse/.
    let finite_size = |tables: &[&str], out: &Path, args: &[&str]| {
        let mut c = durian();
        c.arg("finite-size");
        for t in tables {
            c.arg(docs.join(t));
        }
        c.arg("--out").arg(out).args(args).output().unwrap()
    };
    // Three sizes over one common window: the GLS rows and the per-window rows (each window's
    // own line; sys = their spread), both with a degree of freedom left.
    let three = tmp("finite-size-three");
    let run = finite_size(
        &["finite_size_L40", "finite_size_L55", "collapse_sym"],
        &three,
        &["--bootstrap=20", "--min-rate=1e-5"],
    );
    let text = stdout(&run);
    assert!(run.status.success(), "{text}");
    assert!(text.contains("per rate window"), "{text}");
    let t = durian_collect::table::read_table(&three.join("finite_size.parquet")).unwrap();
    let kind = t.utf8("kind").unwrap();
    let (sys, chi2) = (
        t.f64("phi_inf_sys").unwrap(),
        t.opt_f64("chi2_dof").unwrap(),
    );
    let rows: Vec<usize> = (0..kind.len())
        .filter(|&i| kind[i] == "window_scan")
        .collect();
    assert_eq!(rows.len(), 7, "{kind:?}");
    assert!(
        rows.iter()
            .all(|&i| sys[i] > 0.0 && chi2[i].is_some_and(f64::is_finite)),
        "{sys:?} {chi2:?}"
    );
    // --min-rate gives every size one common window: nothing slower than it enters.
    let two = ["finite_size_L40", "collapse/flow_points.parquet"];
    let windowed = tmp("finite-size-min-rate");
    let run = finite_size(&two, &windowed, &["--bootstrap=20", "--min-rate=1e-5"]);
    let text = stdout(&run);
    assert!(run.status.success(), "{text}");
    let per_size: Vec<&str> = text.lines().filter(|l| l.starts_with("  L = ")).collect();
    assert_eq!(per_size.len(), 2, "{text}");
    assert!(
        per_size.iter().all(|l| l.contains("1.00e-5 <= rate")),
        "{text}"
    );
    let bad = finite_size(&two, &windowed, &["--min-rate=0.5"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--min-rate 0.5"));
    // One size is refused, naming what is missing.
    let one = durian()
        .arg("finite-size")
        .arg(docs.join("finite_size_L40"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(one.status.code(), Some(2));
}

/// Issue 30: `--set` works on `collect` as on every sweep command: it collects the
/// `<stem>+KEY=VALUE` folder `sweep run --set` wrote, against the overridden plan; a results
/// folder (whose name already carries its overrides) refuses it saying what to give instead.
#[test]
fn collect_with_set_collects_the_overridden_sweep() {
    let d = tmp("set");
    let sweep = d.join("sweeps/small.toml");
    std::fs::write(&sweep, SMALL).unwrap();
    let results = d.join("results");
    let out = durian()
        .args(["sweep", "run", "--progress", "never"])
        .arg(&sweep)
        .arg("--results")
        .arg(&results)
        .args(["--set", "phi=0.88", "--set", "strain=0.04"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (code, text) = collect_out(
        &sweep,
        &results,
        &["--set", "phi=0.88", "--set", "strain=0.04"],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("note: --set phi=0.88 replaces the axis `phi` (2 values) of [axes]"),
        "{text}"
    );
    assert!(text.contains("1 job folders, 1 averaged"), "{text}");
    let tables = results.join("small+phi=0.88+strain=0.04/tables");
    let fc = durian_collect::table::read_table(&tables.join("flow_curves.parquet")).unwrap();
    assert_eq!(fc.f64("phi").unwrap(), [0.88]);
    let base: serde_json::Value = serde_json::from_str(&fc.metadata["sweep.base_scene"]).unwrap();
    assert_eq!(base["phi"], 0.88, "{base}");
    assert_eq!(base["strain"], 0.04, "{base}");
    assert!(
        !results.join("small").exists(),
        "the plain sweep was never run"
    );

    // Overrides never run: the message gives the command that would make them.
    let (code, text) = collect_out(&sweep, &results, &["--set", "phi=0.9"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("no results yet") && text.contains("small.toml --set phi=0.9`"),
        "{text}"
    );
    // A bad override is an input error, as on the sweep commands.
    let (code, text) = collect_out(&sweep, &results, &["--set", "phee=0.9"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("did you mean `phi`"), "{text}");
    // A results folder takes no --set: its name already says what was overridden.
    let folder = results.join("small+phi=0.88+strain=0.04");
    let (code, text) = collect_out(&folder, &results, &["--set", "phi=0.88"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("overrides apply to a sweep file") && text.contains("without --set"),
        "{text}"
    );
}

/// Issue 30: the column docs say what the data show. The elastic stress is symmetric (contact
/// forces are central), the viscous one is not; a key the scene derives from a swept one (here
/// `dt` = 10⁻³/γ̇ from the rate) is a column but not called swept.
#[test]
fn column_docs_match_the_data_stress_symmetry_and_derived_keys() {
    let d = tmp("docs");
    let sweep = d.join("sweeps/docs.toml");
    std::fs::write(
        &sweep,
        SMALL.replace("shear_rate = 1e-2\n", "").replace(
            "phi = [0.86, 0.9]",
            "phi = [0.9]\nshear_rate = [1e-2, 3e-2]",
        ),
    )
    .unwrap();
    let results = d.join("results");
    run_sweep(&sweep, &results);
    let (code, text) = collect_out(&sweep, &results, &[]);
    assert_eq!(code, Some(0), "{text}");
    let fc = durian_collect::table::read_table(&results.join("docs/tables/flow_curves.parquet"))
        .unwrap();
    let doc = |c: &str| fc.column(c).unwrap().spec.doc.to_string();
    let (e_xy, e_yx) = (fc.f64("sxy_e").unwrap(), fc.f64("syx_e").unwrap());
    let (v_xy, v_yx) = (fc.f64("sxy_v").unwrap(), fc.f64("syx_v").unwrap());
    for i in 0..fc.num_rows() {
        assert!(
            (e_xy[i] - e_yx[i]).abs() <= 1e-9 * e_xy[i].abs(),
            "{e_xy:?} {e_yx:?}"
        );
        assert!(
            (v_xy[i] - v_yx[i]).abs() > 1e-6 * v_xy[i].abs(),
            "{v_xy:?} {v_yx:?}"
        );
    }
    assert!(doc("syx_e").contains("= σᵉ_xy"), "{}", doc("syx_e"));
    assert!(!doc("syx_e").contains("torque"), "{}", doc("syx_e"));
    assert!(doc("syx_v").contains("≠ σᵛ_xy"), "{}", doc("syx_v"));
    // dt follows the rate, and is a column, labelled as possibly derived.
    assert_eq!(fc.f64("dt").unwrap(), [0.1, 1e-3 / 3e-2]);
    let dt = doc("dt");
    assert!(
        dt.contains("derived from a swept key") && !dt.starts_with("swept scene key"),
        "{dt}"
    );
}
