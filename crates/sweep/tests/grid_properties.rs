//! Grid expansion properties (proptest): ids and plan order do not depend on the order of axes
//! in the file; adding a value to an axis adds exactly the new jobs and keeps every old id;
//! decimal ranges equal the numbers a person would type; and a golden id pins the hash itself.

use durian_sweep::{expand, SweepSpec};
use proptest::prelude::*;
use std::collections::BTreeSet;

/// Small scenes, so resolving is cheap; `strain` 2 keeps `transient` (1.5) valid.
const BASE: &str = "[base]\nn = 40\nstrain = 2\n";

/// A generated axis: its key and TOML list of values.
fn axis_values() -> impl Strategy<Value = Vec<(String, Vec<String>)>> {
    let phi = prop::collection::btree_set(800u32..950, 1..4).prop_map(|s| {
        s.into_iter()
            .map(|v| format!("{}", v as f64 / 1000.0))
            .collect()
    });
    let rate = prop::collection::btree_set(1u32..6, 1..3)
        .prop_map(|s| s.into_iter().map(|e| format!("1e-{e}")).collect());
    let seed = prop::collection::btree_set(1u32..50, 1..3)
        .prop_map(|s| s.into_iter().map(|v| v.to_string()).collect());
    let k = prop::collection::btree_set(1u32..4, 1..3)
        .prop_map(|s| s.into_iter().map(|v| format!("{v}.0")).collect());
    (phi, rate, seed, k).prop_map(|(p, r, s, k)| {
        vec![
            ("phi".to_string(), p),
            ("shear_rate".to_string(), r),
            ("seed".to_string(), s),
            ("k".to_string(), k),
        ]
    })
}

fn render(axes: &[(String, Vec<String>)]) -> String {
    let mut t = format!("{BASE}[axes]\n");
    for (k, v) in axes {
        t.push_str(&format!("{k} = [{}]\n", v.join(", ")));
    }
    t
}

fn jobs(text: &str) -> Vec<(String, String)> {
    let plan = expand(&SweepSpec::from_str_named(text, "p").unwrap()).unwrap();
    plan.jobs.into_iter().map(|j| (j.name, j.id)).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn ids_and_order_ignore_axis_order(axes in axis_values(), perm in Just(()).prop_perturb(|_, mut rng| {
        let mut p: Vec<usize> = (0..4).collect();
        for i in (1..4).rev() { p.swap(i, (rng.next_u32() as usize) % (i + 1)); }
        p
    })) {
        let shuffled: Vec<_> = perm.iter().map(|&i| axes[i].clone()).collect();
        prop_assert_eq!(jobs(&render(&axes)), jobs(&render(&shuffled)));
    }

    #[test]
    fn adding_a_value_adds_exactly_the_new_jobs(axes in axis_values(), which in 0usize..4, extra in 0u32..1000) {
        let before = jobs(&render(&axes));
        let mut grown = axes.clone();
        let new_value = match grown[which].0.as_str() {
            "phi" => format!("{}", 0.7 + extra as f64 / 10_000.0),
            "shear_rate" => format!("{}e-7", 1 + extra % 9),
            "seed" => (1000 + extra).to_string(),
            _ => format!("{}.5", 4 + extra % 5),
        };
        grown[which].1.push(new_value);
        let after = jobs(&render(&grown));
        let old: BTreeSet<_> = before.iter().cloned().collect();
        let new: BTreeSet<_> = after.iter().cloned().collect();
        prop_assert!(old.is_subset(&new), "every finished job keeps its name and id");
        let others: usize = axes.iter().enumerate().filter(|(i, _)| *i != which).map(|(_, a)| a.1.len()).product();
        prop_assert_eq!(new.len() - old.len(), others);
    }

    #[test]
    fn decimal_ranges_are_what_a_person_types(from in 100u32..900, step in 1u32..50, count in 1u32..40) {
        // Values in thousandths, written as decimal literals; `to` lands on the last value.
        let dec = |t: u32| format!("{}.{:03}", t / 1000, t % 1000);
        let to = from + step * (count - 1);
        let text = format!(
            "{BASE}[axes]\nphi = {{ from = {}, to = {}, step = {} }}\n",
            dec(from), dec(to), dec(step)
        );
        let spec = SweepSpec::from_str_named(&text, "p").unwrap();
        let got: Vec<f64> = spec.grids[0].axes["phi"].iter().map(|v| v.as_f64().unwrap()).collect();
        let want: Vec<f64> = (0..count).map(|i| dec(from + i * step).parse().unwrap()).collect();
        prop_assert_eq!(got, want);
    }
}

/// One id pinned: if this changes, every finished job of every user's sweep would be orphaned
/// and re-run. New scene keys with defaults do not change it (they are compared with
/// `crates/sweep/src/id_baseline.json`); a renamed key, a changed default of an existing key or
/// a changed derivation (n, lx, dt) does. If that is intended, update the id here and say so.
#[test]
fn golden_id() {
    let j = jobs(&format!(
        "{BASE}[axes]\nphi = [0.8424]\nshear_rate = [1e-4]\nseed = [1]\n"
    ));
    assert_eq!(j[0].0, "phi0.8424_gd1e-4_s1");
    assert_eq!(j[0].1, GOLDEN, "job ids changed: see this test's doc");
}

// Changed on purpose from 0423d8128642 when the default Δt became min(1, 1e-3/γ̇) (issue 6):
// jobs run under the old default Δt = 0.1 are different runs and are not reused.
const GOLDEN: &str = "1051b1c43741";

/// Fragments of sweep files, good and bad, for the fuzz test below.
const KEYS: &[&str] = &[
    "phi",
    "n",
    "box_size",
    "shear_rate",
    "strain",
    "transient",
    "seed",
    "dt",
    "force",
    "init",
    "dissipation",
    "k",
    "phee",
    "",
    "run",
    "axes",
    "base",
    "from",
    "to",
    "step",
    "per_decade",
];
const VALUES: &[&str] = &[
    "0.85",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "\"x\"",
    "true",
    "[]",
    "[0.8, 0.9]",
    "[[1]]",
    "{ from = 0.8, to = 0.9, step = 0.01 }",
    "{ from = 1e-300, to = 1e300, per_decade = 1000 }",
    "{ from = 0, to = 1e18, step = 1e-18 }",
    "{ from = 1, to = 9223372036854775807 }",
    "{ from = 1e-6, to = 1e-1, per_decade = 0 }",
    "{ file = \"missing.json\" }",
    "\"durian\"",
    "\"mean_field\"",
    "1979-05-27",
    "{}",
    "{ from = \"0.8\", to = \"0.9\", step = \"0.001\" }",
    "2",
    "100000",
    "{ from = 0.9, to = 0.1, step = 0.1 }",
];
const HEADERS: &[&str] = &[
    "[base]",
    "[axes]",
    "[run]",
    "[[grid]]",
    "[grid.axes]",
    "[base.x]",
    "[",
    "",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Malformed files of every kind give an error, never a panic; a file that parses expands
    /// or is refused with a message.
    #[test]
    fn malformed_sweep_files_never_panic(
        lines in prop::collection::vec((0..HEADERS.len(), 0..KEYS.len(), 0..VALUES.len(), any::<bool>()), 0..12),
        cut in any::<prop::sample::Index>(),
        junk in prop::collection::vec(any::<u8>(), 0..8),
    ) {
        let mut text = String::new();
        for (h, k, v, header) in lines {
            if header {
                text.push_str(HEADERS[h]);
                text.push('\n');
            }
            text.push_str(&format!("{} = {}\n", KEYS[k], VALUES[v]));
        }
        let text = if text.is_empty() { text } else {
            let mut end = cut.index(text.len() + 1);
            while !text.is_char_boundary(end) { end -= 1; }
            text[..end].to_string()
        };
        let mut text = text;
        text.push_str(&String::from_utf8_lossy(&junk));
        match SweepSpec::from_str_named(&text, "fuzz") {
            Ok(spec) => match expand(&spec) {
                Ok(plan) => prop_assert!(!plan.jobs.is_empty()),
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            },
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
