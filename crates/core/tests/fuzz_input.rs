//! Bad input, fuzzed (issue 7): the scene parser (`Scene::from_json_value`,
//! `Scene::from_toml_str`, `Scene::resolve`) and the configuration loader
//! (`Configuration::load`) meet thousands of malformed inputs — wrong types, NaN/inf spelled as
//! strings or TOML floats, negatives, huge numbers, unknown keys, random and truncated text,
//! non-UTF-8 bytes — and must answer each with `Ok` or their error type, never a panic.
//!
//! Every call runs under `catch_unwind`, so a panic is reported with the input that caused it
//! rather than aborting the run. Accepted input must also make sense downstream: a scene that
//! resolves has a finite positive box and time step and at least two bubbles; a configuration
//! that loads validates again and builds a simulation (or refuses it by error) that steps
//! without panicking. Randomness is seeded (proptest's deterministic ChaCha), so a failure
//! reproduces; each test prints how many inputs it tried and how they were answered.

use durian_core::config::{Configuration, FORMAT};
use durian_core::scene::SCENE_KEYS;
use durian_core::{Scene, SceneError, Simulation};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use serde_json::{json, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A deterministic runner of `cases` inputs that does not write regression files.
fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

/// How the inputs of one test were answered, for the reliability table (docs/reliability.md).
#[derive(Default, Debug)]
struct Tally {
    tried: AtomicUsize,
    refused: AtomicUsize,
    accepted: AtomicUsize,
    resolved: AtomicUsize,
    /// Loaded configurations whose bubbles were left outside the box (a known bug).
    outside: AtomicUsize,
}

impl Tally {
    fn print(&self, what: &str) {
        println!(
            "fuzz {what}: {} inputs, {} refused with an error, {} accepted, {} resolved/stepped, \
             {} left outside the box, 0 panics",
            self.tried.load(Ordering::Relaxed),
            self.refused.load(Ordering::Relaxed),
            self.accepted.load(Ordering::Relaxed),
            self.resolved.load(Ordering::Relaxed),
            self.outside.load(Ordering::Relaxed)
        );
    }
}

/// Scratch directory of this test binary (cargo's per-target tmp dir).
fn tmp_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz_input");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A fresh path in the scratch directory (unique per process and call).
fn tmp_path(stem: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, Ordering::Relaxed);
    tmp_dir().join(format!("{stem}-{}-{k}.json", std::process::id()))
}

/// A valid configuration: 16 bubbles on a lattice, half small, half large.
fn valid_configuration() -> Configuration {
    let (mut x, mut y, mut r) = (vec![], vec![], vec![]);
    for i in 0..16 {
        x.push(1.5 + 3.0 * (i % 4) as f64);
        y.push(1.5 + 3.0 * (i / 4) as f64);
        r.push(if i % 2 == 0 { 1.0 } else { 1.4 });
    }
    Configuration {
        format: FORMAT.into(),
        lx: 12.0,
        ly: 12.0,
        strain: 0.0,
        offset: 0.0,
        x,
        y,
        r,
        vx: vec![],
        vy: vec![],
    }
}

/// Paths an `init = { file = .. }` may name: missing, a directory, garbage, truncated, valid.
/// (Never a device such as /dev/zero: `Configuration::load` reads the whole file; see the
/// report of issue 7.)
fn init_paths() -> &'static [String] {
    static PATHS: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    PATHS.get_or_init(|| {
        let d = tmp_dir();
        let garbage = d.join("garbage.json");
        std::fs::write(&garbage, b"\xff\xfe{ not json").unwrap();
        let valid = d.join("valid.json");
        let text = serde_json::to_vec(&valid_configuration()).unwrap();
        std::fs::write(&valid, &text).unwrap();
        let cut = d.join("truncated.json");
        std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
        [
            d.join("missing.json"),
            d.clone(),
            garbage,
            cut,
            valid,
            PathBuf::new(),
        ]
        .iter()
        .map(|p| p.display().to_string())
        .collect()
    })
}

/// Leaf JSON values: plausible and implausible numbers, NaN/inf as strings, other types.
fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => (-2.0..2.0f64).prop_map(Value::from),
        2 => (0.0..100.0f64).prop_map(Value::from),
        2 => any::<f64>().prop_map(Value::from),
        2 => prop::sample::select(vec![
            0.0, -0.0, 1.0, -1.0, 1e-300, 5e-324, 1e300, -1e300, f64::MAX, f64::MIN_POSITIVE,
            0.85, 1.5, 1.5000000000000002, 1e6, 1e7, 1e3, 2.8, 1e-2, 1e-7,
        ])
        .prop_map(Value::from),
        2 => any::<i64>().prop_map(Value::from),
        1 => any::<u64>().prop_map(Value::from),
        1 => (0u64..100).prop_map(Value::from),
        2 => prop::sample::select(vec![
            "NaN", "nan", "inf", "-inf", "Infinity", "1e999", "", "0.85", "durian", "mean_field",
            "implicit", "euler", "cg", "direct", "random", "file", "overlap", "true", "null",
        ])
        .prop_map(Value::from),
        1 => "\\PC{0,12}".prop_map(Value::from),
        1 => any::<bool>().prop_map(Value::from),
        1 => Just(Value::Null),
        1 => prop::sample::select(init_paths().to_vec()).prop_map(|p| json!({ "file": p })),
        1 => Just(json!({ "file": 3 })),
        1 => Just(json!({ "random": null })),
    ]
}

/// Any JSON value a key may be given, leaves or small arrays and objects of them.
fn value() -> impl Strategy<Value = Value> {
    leaf().prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::from),
            prop::collection::btree_map("[a-z]{1,5}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Scene keys, mostly valid, some unknown, misspelt or wrongly cased.
fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => prop::sample::select(SCENE_KEYS.to_vec()).prop_map(String::from),
        1 => "[a-z_]{1,12}",
        1 => prop::sample::select(vec!["PHI", "phi ", "Phi", "shear-rate", "dT", "", "scene"])
            .prop_map(String::from),
    ]
}

/// What every accepted scene must satisfy, and the resolve step under `catch_unwind`.
fn check_accepted(scene: &Scene, input: &str, tally: &Tally) {
    tally.accepted.fetch_add(1, Ordering::Relaxed);
    let resolved = catch_unwind(AssertUnwindSafe(|| scene.resolve()))
        .unwrap_or_else(|_| panic!("resolve() panicked on {input}"));
    if let Ok(r) = resolved {
        tally.resolved.fetch_add(1, Ordering::Relaxed);
        assert!(
            r.lx.is_finite() && r.lx > 0.0 && r.ly.is_finite() && r.ly > 0.0,
            "{input}: box {} x {}",
            r.lx,
            r.ly
        );
        assert!(r.dt.is_finite() && r.dt > 0.0, "{input}: dt {}", r.dt);
        assert!(r.n() >= 2, "{input}: n {}", r.n());
        assert!(r.lx > 4.0 * r.r_large && r.ly > 4.0 * r.r_large, "{input}");
        // The canonical text (the job's identity) is produced for every resolved scene.
        let _ = catch_unwind(AssertUnwindSafe(|| r.canonical_json()))
            .unwrap_or_else(|_| panic!("canonical_json() panicked on {input}"));
    }
}

/// Parses a JSON scene under `catch_unwind` and checks the answer.
fn check_json(v: &Value, tally: &Tally) {
    tally.tried.fetch_add(1, Ordering::Relaxed);
    let input = v.to_string();
    let out = catch_unwind(AssertUnwindSafe(|| Scene::from_json_value(v.clone())))
        .unwrap_or_else(|_| panic!("from_json_value panicked on {input}"));
    match out {
        Ok(scene) => check_accepted(&scene, &input, tally),
        Err(e) => {
            tally.refused.fetch_add(1, Ordering::Relaxed);
            // A wrong type under a single known key is reported under that key's name.
            if let (SceneError::Parse(_) | SceneError::BadValue { .. }, Value::Object(m)) = (&e, v)
            {
                if m.len() == 1 {
                    let k = m.keys().next().unwrap();
                    assert!(
                        e.to_string().contains(k.as_str()),
                        "{input}: `{e}` does not name `{k}`"
                    );
                    if let SceneError::BadValue { key, .. } = &e {
                        assert_eq!(key, k, "{input}");
                    }
                }
            }
            assert!(!e.to_string().is_empty());
        }
    }
}

#[test]
fn scene_json_objects_never_panic() {
    let tally = Tally::default();
    let objects = prop::collection::btree_map(key(), value(), 0..8)
        .prop_map(|m| Value::Object(m.into_iter().collect()));
    runner(2000)
        .run(&objects, |v| {
            check_json(&v, &tally);
            Ok(())
        })
        .unwrap();
    // Not objects at all.
    runner(200)
        .run(&value(), |v| {
            check_json(&v, &tally);
            Ok(())
        })
        .unwrap();
    tally.print("scene JSON objects");
}

/// Right-hand sides of TOML lines: valid values, TOML's own nan/inf, dates, bad syntax.
fn toml_value() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (-2.0..2.0f64).prop_map(|v| format!("{v}")),
        2 => prop::sample::select(vec![
            "nan", "+nan", "-nan", "inf", "+inf", "-inf", "1e999", "-1e999", "0", "-0.0",
            "1e-300", "1e300", "99999999999999999999", "-9223372036854775808", "0x10", "1_000",
            "true", "false", "\"NaN\"", "\"inf\"", "\"durian\"", "\"mean_field\"", "\"cg\"",
            "\"implicit\"", "\"random\"", "[1, 2]", "[]", "{ file = \"none.json\" }",
            "{ file = 3 }", "1979-05-27T07:32:00Z", "07:32:00", "'lit'", "\"\"\"multi\"\"\"",
            "", "=", "\"unterminated", "[1, \"a\"]", "{", "0.85 # comment", "1.", ".5",
        ])
        .prop_map(String::from),
        1 => "\\PC{0,10}",
    ]
}

fn toml_text() -> impl Strategy<Value = String> {
    let line = || (key(), toml_value()).prop_map(|(k, v)| format!("{k} = {v}\n"));
    prop_oneof![
        4 => prop::collection::vec(line(), 0..8).prop_map(|l| l.concat()),
        2 => prop::collection::vec(line(), 0..6).prop_map(|l| format!("[scene]\n{}", l.concat())),
        1 => "\\PC{0,200}",
        1 => "[\\[\\]=a-z0-9 \"\\.\n{},#]{0,120}",
    ]
}

/// Parses TOML text under `catch_unwind` and checks the answer.
fn check_toml(text: &str, tally: &Tally) {
    tally.tried.fetch_add(1, Ordering::Relaxed);
    let out = catch_unwind(AssertUnwindSafe(|| Scene::from_toml_str(text)))
        .unwrap_or_else(|_| panic!("from_toml_str panicked on {text:?}"));
    match out {
        Ok(scene) => check_accepted(&scene, text, tally),
        Err(e) => {
            tally.refused.fetch_add(1, Ordering::Relaxed);
            assert!(!e.to_string().is_empty());
        }
    }
}

#[test]
fn scene_toml_text_never_panics() {
    let tally = Tally::default();
    runner(2000)
        .run(&toml_text(), |t| {
            check_toml(&t, &tally);
            Ok(())
        })
        .unwrap();
    tally.print("scene TOML text");
}

/// Valid scene files as a person writes them.
const VALID_SCENES: &[&str] = &[
    "phi = 0.87\nshear_rate = 1e-3\nstrain = 2.0\nbox_size = 20.0\nseed = 4\n",
    "[scene]\nphi = 0.9\nshear_rate = 0.0\nduration = 50.0\nintegrator = \"implicit\"\n\
     dt = 2.5\nsolver = \"cg\"\ncg_tol = 1e-8\ndissipation = \"durian\"\n",
    "phi = 0.84\nn = 400\nradius_ratio = 1.4\nsmall_fraction = 0.5\nk = 1.0\nb = 1.0\n\
     shear_rate = 1e-2\nstrain = 5.0\nsample_strain = 0.01\ntransient = 1.0\nskin = 0.5\n\
     max_overlap = 0.8\nepsilon = 1e-7\ndissipation = \"mean_field\"\ndt = 0.1\nforce = false\n",
];

#[test]
fn truncated_scene_files_never_panic() {
    let tally = Tally::default();
    for text in VALID_SCENES {
        assert!(Scene::from_toml_str(text).is_ok(), "{text}");
        // Every prefix, cut at each character boundary.
        for (cut, _) in text.char_indices() {
            check_toml(&text[..cut], &tally);
        }
    }
    // Single-character damage: deleting, doubling or replacing one character.
    let damage = (
        0usize..3,
        any::<prop::sample::Index>(),
        any::<char>(),
        0u8..3,
    );
    runner(1500)
        .run(&damage, |(f, at, c, how)| {
            let text = VALID_SCENES[f];
            let mut chars: Vec<char> = text.chars().collect();
            let i = at.index(chars.len());
            match how {
                0 => {
                    chars.remove(i);
                }
                1 => chars.insert(i, chars[i]),
                _ => chars[i] = c,
            }
            check_toml(&chars.into_iter().collect::<String>(), &tally);
            Ok(())
        })
        .unwrap();
    tally.print("truncated/damaged scene files");
}

/// Loads bytes as a configuration file under `catch_unwind`; an accepted one must validate
/// again and build a simulation that steps (or refuses by error) without panicking.
fn check_config_bytes(bytes: &[u8], tally: &Tally) {
    tally.tried.fetch_add(1, Ordering::Relaxed);
    let path = tmp_path("config");
    std::fs::write(&path, bytes).unwrap();
    let shown = String::from_utf8_lossy(&bytes[..bytes.len().min(400)]).into_owned();
    let out = catch_unwind(AssertUnwindSafe(|| Configuration::load(&path)))
        .unwrap_or_else(|_| panic!("Configuration::load panicked on {shown:?}"));
    std::fs::remove_file(&path).unwrap();
    match out {
        Err(e) => {
            tally.refused.fetch_add(1, Ordering::Relaxed);
            assert!(!e.to_string().is_empty());
        }
        Ok(c) => {
            tally.accepted.fetch_add(1, Ordering::Relaxed);
            assert!(c.validate().is_ok(), "{shown}");
            // Few bubbles only: the cell list of a 10⁶-wide box would be huge (see the report).
            if c.x.len() > 32 {
                return;
            }
            let scene = Scene {
                shear_rate: 1e-2,
                strain: 1.0,
                ..Scene::default()
            };
            let json = serde_json::to_string(&c).unwrap();
            // On a thread with a deadline: a step that never ends is a failure, not a stuck run.
            let (built, stepped) = within(20, &json, move || {
                catch_unwind(AssertUnwindSafe(|| {
                    match Simulation::from_configuration(&scene, &c) {
                        Ok(mut sim) => {
                            // A huge finite offset (or coordinate) is left unreduced on load and
                            // a step then never ends (`huge_finite_coordinates_are_wrapped_or_
                            // refused`): count those, step only the rest.
                            if !in_box(&sim) {
                                return (true, false);
                            }
                            let _ = sim.advance(3);
                            (true, true)
                        }
                        Err(_) => (false, false),
                    }
                }))
            })
            .unwrap_or_else(|_| panic!("a loaded configuration panicked in the run: {shown}"));
            if built && stepped {
                tally.resolved.fetch_add(1, Ordering::Relaxed);
            } else if built {
                tally.outside.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

fn in_box(sim: &Simulation) -> bool {
    let b = sim.lees_edwards_box();
    sim.x().iter().all(|x| (0.0..b.lx).contains(x))
        && sim.y().iter().all(|y| (0.0..b.ly).contains(y))
        && (0.0..b.ly).contains(&b.offset)
}

/// Configuration values for each key: valid arrays, wrong lengths, NaN strings, huge, negative.
fn config_object() -> impl Strategy<Value = Value> {
    let base = serde_json::to_value(valid_configuration()).unwrap();
    let keys = vec![
        "format", "lx", "ly", "strain", "offset", "x", "y", "r", "vx", "vy", "extra",
    ];
    let numbers = prop::collection::vec(leaf(), 0..20).prop_map(Value::from);
    let field = prop_oneof![
        3 => leaf(),
        2 => numbers,
        1 => prop::collection::vec(-20.0..20.0f64, 2..20).prop_map(Value::from),
        1 => prop::collection::vec(0.5..2.0f64, 2..20).prop_map(Value::from),
    ];
    (
        prop::collection::btree_map(prop::sample::select(keys.clone()), field, 0..4),
        prop::collection::btree_set(prop::sample::select(keys), 0..3),
    )
        .prop_map(move |(set, drop)| {
            let mut v = base.clone();
            let m = v.as_object_mut().unwrap();
            for k in drop {
                m.remove(k);
            }
            for (k, x) in set {
                m.insert(k.to_string(), x);
            }
            v
        })
}

#[test]
fn configuration_files_never_panic() {
    let tally = Tally::default();
    let valid = serde_json::to_vec(&valid_configuration()).unwrap();
    check_config_bytes(&valid, &tally);
    assert_eq!(
        tally.accepted.load(Ordering::Relaxed),
        1,
        "the valid file loads"
    );
    // Every prefix of a valid file (a torn write).
    for cut in 0..valid.len() {
        check_config_bytes(&valid[..cut], &tally);
    }
    // Valid JSON with wrong, missing, extra, non-finite or huge values.
    runner(1500)
        .run(&config_object(), |v| {
            check_config_bytes(&serde_json::to_vec(&v).unwrap(), &tally);
            Ok(())
        })
        .unwrap();
    // Raw bytes, and a valid file with bytes replaced (mostly non-UTF-8: 0x80..0xff).
    runner(500)
        .run(&prop::collection::vec(any::<u8>(), 0..300), |b| {
            check_config_bytes(&b, &tally);
            Ok(())
        })
        .unwrap();
    let edits = prop::collection::vec((any::<prop::sample::Index>(), 0x80u8..=0xff), 1..4);
    runner(500)
        .run(&edits, |e| {
            let mut b = valid.clone();
            for (at, byte) in e {
                let i = at.index(b.len());
                b[i] = byte;
            }
            check_config_bytes(&b, &tally);
            Ok(())
        })
        .unwrap();
    tally.print("configuration files");
}

/// Runs `f` on a thread and fails if it has not finished after `secs` (a hang is a failure,
/// not a stuck test run).
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .unwrap_or_else(|e| match e {
            std::sync::mpsc::RecvTimeoutError::Timeout => {
                panic!("did not finish within {secs} s (hang) on {what}")
            }
            _ => panic!("panicked on {what}"),
        })
}

#[test]
fn huge_finite_coordinates_are_wrapped_or_refused() {
    let mut cases = vec![];
    for k in ["x", "y", "offset"] {
        for e in [16, 20, 50, 100, 200, 300, 308] {
            for m in [1.0, -1.0, 3.7, -7.3] {
                cases.push((k, m * 10f64.powi(e)));
            }
        }
    }
    // Found by `configuration_files_never_panic`: the first step never ends.
    cases.push(("offset", 8.626759339991453e285));
    // Validation refuses positions beyond 1000 box lengths, so every x/y case above is refused
    // before the wrapping it is meant to test. These are inside the limit and reach it.
    let (lx, ly) = (valid_configuration().lx, valid_configuration().ly);
    for f in [1.0, 1.5, 7.3, 999.9, 1000.0] {
        for m in [1.0, -1.0] {
            cases.push(("x", m * f * lx));
            cases.push(("y", m * f * ly));
        }
    }
    let finite_offsets = cases
        .iter()
        .filter(|(k, v)| *k == "offset" && v.is_finite())
        .count();
    let mut reached = std::collections::BTreeMap::new();
    for (k, v) in cases {
        let mut c = valid_configuration();
        match k {
            "x" => c.x[0] = v,
            "y" => c.y[0] = v,
            _ => c.offset = v,
        }
        if let Err(e) = c.validate() {
            // Only an overflow to infinity or a position beyond 1000 box lengths is refused,
            // and the refusal names the key.
            let l = if k == "x" { lx } else { ly };
            assert!(
                !v.is_finite() || (k != "offset" && v.abs() > 1e3 * l),
                "{k} = {v:e} refused: {e}"
            );
            assert!(
                e.to_string().contains(k),
                "{k} = {v:e}: `{e}` does not name `{k}`"
            );
            continue;
        }
        *reached.entry(k).or_insert(0) += 1;
        let scene = Scene {
            shear_rate: 1e-2,
            strain: 1.0,
            ..Scene::default()
        };
        let ly = c.ly;
        within(20, &format!("{k} = {v:e}"), move || {
            // A valid configuration must load: the wrapping is what this test is about.
            let mut sim = Simulation::from_configuration(&scene, &c)
                .unwrap_or_else(|e| panic!("{k} = {v:e}: a valid configuration refused: {e}"));
            let o = sim.lees_edwards_box().offset;
            assert!(in_box(&sim), "{k} = {v:e}: left outside the box on load");
            assert!(
                (0.0..ly).contains(&o),
                "{k} = {v:e}: offset {o} not reduced"
            );
            let _ = sim.advance(3);
        });
    }
    // Each key's wrapping path ran: the 10 in-range cases for x and y, every finite offset.
    assert_eq!(reached.get("x"), Some(&10), "{reached:?}");
    assert_eq!(reached.get("y"), Some(&10), "{reached:?}");
    assert_eq!(reached.get("offset"), Some(&finite_offsets), "{reached:?}");
}

#[test]
fn nan_and_inf_in_toml_optional_keys_are_refused() {
    for text in [
        "dt = nan",
        "dt = inf",
        "n = nan",
        "shear_rate = 0.0\nduration = inf",
        "solver = \"cg\"\ncg_tol = nan",
    ] {
        let out = Scene::from_toml_str(text);
        assert!(out.is_err(), "{text:?} was accepted: {out:?}");
    }
}
