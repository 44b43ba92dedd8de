//! Generated campaign files (proptest): 10⁵ files per run, valid and broken TOML, extreme
//! numbers, wrong types, huge and overflowing grids, truncations and stray bytes. Each must give
//! a one-line error naming the file or a valid plan whose job count is bounded before
//! expansion; none may panic. In-process (parse → validate → memory check → expand), so the
//! 10⁵ cases take seconds.

use super::*;
use crate::engine::graph;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// Numbers as a user (or a typo) might write them.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::sample::select(vec![
            "0", "-0", "1", "-1", "2", "15", "16", "32", "64", "4194304", "4194305", "100000", "100001",
            "9223372036854775807", "-9223372036854775808", "99999999999999999999", "0x10", "1_000",
            "0.0", "-0.0", "1e-3", "1e-2", "0.1", "0.2", "0.2000001", "-0.2", "1e-6", "1e-10", "5e-324",
            "1e-300", "1e300", "1.7976931348623157e308", "inf", "-inf", "nan", "+nan", "10", "10.5", "1e3",
            "1e4", "0.85", "0.99", "1.0", "2.5", "1e-12", "1e12", "1e15",
        ])
        .prop_map(str::to_string),
        2 => any::<i64>().prop_map(|i| i.to_string()),
        2 => any::<f64>().prop_filter("finite", |x| x.is_finite()).prop_map(|x| format!("{x:e}")),
        2 => (1u32..1000, -12i32..3).prop_map(|(m, e)| format!("{m}e{e}")),
    ]
}

/// Any TOML value, right type or not.
fn value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        6 => number(),
        1 => Just("\"x\"".to_string()),
        1 => Just("\"\"".to_string()),
        1 => Just("true".to_string()),
        1 => Just("1979-05-27".to_string()),
        1 => Just("[]".to_string()),
        1 => Just("{}".to_string()),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec((key(), inner), 0..3).prop_map(|v| {
                format!("{{ {} }}", v.iter().map(|(k, x)| format!("{k} = {x}")).collect::<Vec<_>>().join(", "))
            }),
        ]
    })
}

/// A key, known somewhere or not.
fn key() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "from",
        "to",
        "per_decade",
        "count",
        "base",
        "dphi",
        "gamma",
        "n",
        "bogus",
        "x_y",
        "Version",
    ])
}

/// A log range, often overflowing or huge.
fn range() -> impl Strategy<Value = String> {
    (number(), number(), prop_oneof![4 => (1i64..6).prop_map(|k| k.to_string()), 1 => number()], 0u8..10).prop_map(
        |(from, to, per_decade, shape)| match shape {
            0 => format!("{{ from = {from}, to = {to} }}"),
            1 => format!("{{ from = {from}, to = {to}, per_decade = {per_decade}, extra = 1 }}"),
            2 => format!("{{ from = 1e-10, to = {to}, per_decade = {per_decade} }}"),
            3 => format!("{{ from = 1e-6, to = 1e-1, per_decade = {per_decade} }}"),
            _ => format!("{{ from = {from}, to = {to}, per_decade = {per_decade} }}"),
        },
    )
}

/// A grid: a value, a range, or a list mixing them.
fn grid() -> impl Strategy<Value = String> {
    let item = prop_oneof![3 => number(), 2 => range(), 1 => value()];
    prop_oneof![
        2 => number(),
        3 => range(),
        4 => prop::collection::vec(item, 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => value(),
    ]
}

/// One `key = value` line of a table: a known key (grid-valued or scalar) or an unknown one.
fn line(keys: &'static [&'static str], grids: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (prop::sample::select(grids), grid()).prop_map(|(k, g)| format!("{k} = {g}")),
        3 => (prop::sample::select(keys), number()).prop_map(|(k, v)| format!("{k} = {v}")),
        1 => (prop::sample::select(keys), value()).prop_map(|(k, v)| format!("{k} = {v}")),
        1 => (key(), value()).prop_map(|(k, v)| format!("{k} = {v}")),
    ]
}

fn table(
    name: &'static str,
    keys: &'static [&'static str],
    grids: &'static [&'static str],
) -> impl Strategy<Value = String> {
    prop::collection::vec(line(keys, grids), 0..5).prop_map(move |lines| format!("[{name}]\n{}\n", lines.join("\n")))
}

/// A grid of values a protocol accepts (a list, a range, or both).
fn sane_grid(values: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        2 => prop::sample::subsequence(values.to_vec(), 1..=values.len().min(3)).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => prop::sample::select(values.to_vec()).prop_map(str::to_string),
        1 => (1i64..4, prop::sample::select(vec!["1e-3", "1e-2", "1e-1"]))
            .prop_map(|(k, to)| format!("{{ from = 1e-4, to = {to}, per_decade = {k} }}")),
    ]
}

/// The protocol tables as a careful user writes them (each may be absent).
fn sane_tables() -> impl Strategy<Value = String> {
    const DPHI: &[&str] = &["1e-3", "1e-2", "-1e-2", "0.1", "0.0"];
    const GAMMA: &[&str] = &["1e-4", "1e-3", "-1e-3", "0.5"];
    const OMEGA: &[&str] = &["1e-3", "1e-2", "1.0"];
    (
        prop::option::of(sane_grid(DPHI).prop_map(|d| format!("[aqs]\ndphi = {d}\n"))),
        prop::option::of(
            (sane_grid(DPHI), sane_grid(GAMMA)).prop_map(|(d, g)| format!("[step]\ndphi = {d}\ngamma = {g}\n")),
        ),
        prop::option::of(
            (sane_grid(DPHI), sane_grid(OMEGA), sane_grid(GAMMA))
                .prop_map(|(d, w, g)| format!("[oscillatory]\ndphi = {d}\nomega = {w}\ngamma = {g}\n")),
        ),
        prop::option::of(
            (sane_grid(DPHI), sane_grid(GAMMA)).prop_map(|(d, g)| format!("[modes]\ndphi = {d}\ngamma = {g}\n")),
        ),
        prop::option::of(Just("[prepare]\nphi_start = 0.8\n[packing]\nmin_step = 1e-6\n".to_string())),
    )
        .prop_map(|(a, s, o, m, p)| [a, s, o, m, p].into_iter().flatten().collect())
}

/// The head of a campaign file as anyone may write it: version, name, `n`, perhaps `alpha`,
/// seeds.
fn head() -> impl Strategy<Value = (String, String, String, Option<String>, String)> {
    (
        prop_oneof![6 => Just("1".to_string()), 1 => number()],
        prop_oneof![6 => Just("\"fuzz\"".to_string()), 1 => value()],
        prop_oneof![3 => Just("32".to_string()), 1 => number()],
        prop::option::of(number()),
        prop_oneof![
            3 => (1i64..4, 0i64..100).prop_map(|(c, b)| format!("{{ count = {c}, base = {b} }}")),
            1 => (number(), number()).prop_map(|(c, b)| format!("{{ count = {c}, base = {b} }}")),
            1 => prop::collection::vec(number(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
            1 => value(),
        ],
    )
}

/// Every table of a campaign file (each may be absent), with its keys and its grids.
type Tables = (Option<String>, Option<String>, Option<String>, Option<String>, Option<String>, Option<String>);

/// The tables as anyone may write them: known keys with any values, unknown keys.
fn tables() -> impl Strategy<Value = Tables> {
    (
        prop::option::of(table(
            "prepare",
            &[
                "phi_start",
                "compression_step",
                "phi_max",
                "coarse_decompression_step",
                "fine_decompression_step",
                "fine_energy_threshold",
                "jamming_energy_threshold",
                "mean_force_tolerance",
                "max_iterations",
            ],
            &["phi_start"],
        )),
        prop::option::of(table("packing", &["relative_step", "min_step", "max_step"], &["min_step"])),
        prop::option::of(table(
            "aqs",
            &[
                "gamma_max",
                "gamma_first",
                "gamma_log_end",
                "points_per_decade",
                "linear_increment",
                "drop_threshold",
                "mean_force_tolerance",
            ],
            &["dphi"],
        )),
        prop::option::of(table(
            "step",
            &["dt", "t_max", "mean_force_tolerance", "points_per_decade", "steps_per_advance"],
            &["dphi", "gamma"],
        )),
        prop::option::of(table(
            "oscillatory",
            &["dt", "max_cycles", "displacement_tolerance", "modulus_tolerance"],
            &["dphi", "omega", "gamma"],
        )),
        prop::option::of(table("modes", &["dphi", "gamma"], &["dphi", "gamma"])),
    )
}

/// Damage to a file's text: none, a truncation at a byte (`0`), or a character inserted (`1`).
type Damage = Option<(u8, usize, char)>;

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        12 => Just(None),
        1 => (0usize..400).prop_map(|i| Some((0u8, i, '\0'))),
        1 => (0usize..400, any::<char>()).prop_map(|(i, c)| Some((1u8, i, c))),
        1 => (0usize..400, prop::sample::select(vec!['=', '[', ']', '{', '"', '\n', '#', ','])).prop_map(|(i, c)| Some((1u8, i, c))),
    ]
}

/// `t` with `damage` done to it (at the character boundary at or before its byte).
fn damaged(mut t: String, damage: Damage) -> String {
    let boundary = |t: &str, i: usize| {
        let mut at = i.min(t.len());
        while !t.is_char_boundary(at) {
            at -= 1;
        }
        at
    };
    match damage {
        Some((0, i, _)) => {
            let cut = boundary(&t, i);
            t.truncate(cut);
        }
        Some((_, i, c)) => {
            let at = boundary(&t, i);
            t.insert(at, c);
        }
        None => {}
    }
    t
}

/// A file of `head()` and `tables()`, then `damaged`.
fn written(
    (version, name, n, alpha, seeds): (String, String, String, Option<String>, String),
    tables: Tables,
) -> String {
    let mut t = format!("version = {version}\nname = {name}\nn = {n}\n");
    if let Some(alpha) = alpha {
        t.push_str(&format!("alpha = {alpha}\n"));
    }
    t.push_str(&format!("seeds = {seeds}\n"));
    let (p, k, a, s, o, m) = tables;
    for section in [p, k, a, s, o, m].into_iter().flatten() {
        t.push_str(&section);
    }
    t
}

/// The head of a campaign file as a careful user writes it: `n` and seeds.
fn sane_head() -> impl Strategy<Value = (&'static str, String)> {
    (
        prop::sample::select(vec!["16", "32", "64", "1156", "4194304"]),
        prop_oneof![
            Just("{ count = 2, base = 1 }".to_string()),
            Just("[3, 1, 2]".to_string()),
            (1i64..5).prop_map(|c| format!("{{ count = {c} }}"))
        ],
    )
}

/// A whole campaign file, mostly well formed, then perhaps damaged.
fn campaign_text() -> impl Strategy<Value = String> {
    let junk = prop::collection::vec(any::<char>(), 0..120).prop_map(|v| v.into_iter().collect::<String>());
    prop_oneof![
        12 => (sane_head(), sane_tables(), prop::option::of(line(&["alpha"], &["alpha"])))
            .prop_map(|((n, seeds), tables, extra)| {
                let extra = extra.map(|l| format!("{l}\n")).unwrap_or_default();
                format!("version = 1\nname = \"fuzz\"\nn = {n}\n{extra}seeds = {seeds}\n{tables}")
            }),
        20 => (head(), tables(), damage()).prop_map(|(head, tables, damage)| damaged(written(head, tables), damage)),
        1 => junk,
    ]
}

/// The property: a one-line error naming the file, or a plan whose job count is bounded and
/// whose expansion (done when small) is consistent. Returns whether the plan was valid.
fn check(text: &str) -> Result<bool, TestCaseError> {
    let file = Path::new("fuzz.toml");
    match parse(text, file) {
        Err(e) => {
            let m = e.to_string();
            prop_assert!(!m.contains('\n') && !m.contains('\r'), "one line: {m:?}\nfrom:\n{text}");
            prop_assert!(m.starts_with("fuzz.toml: "), "names the file: {m}");
            Ok(false)
        }
        Ok(c) => {
            let estimate = c.job_count_estimate();
            prop_assert!(estimate <= MAX_JOBS, "{estimate} jobs accepted\n{text}");
            let limit = MemoryLimit { bytes: 1 << 30, origin: "test".into() };
            if let Err(e) = c.check_memory(&limit) {
                let m = e.to_string();
                prop_assert!(!m.contains('\n') && m.contains(&format!("n = {}", c.n)), "{m}");
            }
            if estimate <= 64 {
                let jobs = graph::expand(&c);
                prop_assert!(
                    !jobs.is_empty() && jobs.len() as u64 <= estimate,
                    "{} jobs > estimate {estimate}",
                    jobs.len()
                );
                let mut seen = std::collections::HashSet::new();
                for j in &jobs {
                    prop_assert!(j.inputs.iter().all(|i| seen.contains(i)), "inputs first");
                    prop_assert!(seen.insert(j.key.clone()), "keys once");
                }
            }
            Ok(true)
        }
    }
}

#[test]
fn generated_campaign_files_give_one_line_errors_or_valid_plans_never_a_panic() {
    const CASES: u32 = 100_000;
    let config = Config { cases: CASES, failure_persistence: None, ..Config::default() };
    // a fixed seed: the same 10⁵ files every run (a failure replays)
    let mut runner =
        TestRunner::new_with_rng(config, proptest::test_runner::TestRng::deterministic_rng(config_algorithm()));
    let valid = std::cell::Cell::new(0u32);
    let result = runner.run(&campaign_text(), |text| {
        let ok = std::panic::catch_unwind(|| check(&text))
            .map_err(|_| TestCaseError::fail(format!("panicked on:\n{text}")))??;
        valid.set(valid.get() + ok as u32);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // the generator reaches both sides of the property
    let v = valid.get();
    eprintln!("{v} valid plans of {CASES} generated campaign files");
    assert!(v > CASES / 20 && v < CASES * 3 / 4, "{v} valid plans of {CASES}");
}

fn config_algorithm() -> proptest::test_runner::RngAlgorithm {
    proptest::test_runner::RngAlgorithm::ChaCha
}

#[test]
fn an_overflowing_range_gets_the_one_line_error() {
    for (range, want) in [
        (
            "{ from = 1e-10, to = 1e300, per_decade = 100 }",
            "field `aqs.dphi` = 31001 points is out of range (allowed: at most 10000 points)",
        ),
        ("{ from = 1e-10, to = 1e300, per_decade = 1 }", "field `aqs.dphi` = 1e0 is out of range"),
        ("{ from = 5e-324, to = 1.7976931348623157e308, per_decade = 100 }", "= 63157 points is out of range"),
    ] {
        let text = format!("version = 1\nname = \"x\"\nn = 32\nseeds = [1]\n[aqs]\ndphi = {range}\n");
        let e = parse(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    let r = LogRange { from: 1e-10, to: 1e300, per_decade: 100 };
    assert_eq!(log_point_count(&r), 31001);
    assert_eq!(log_point_count(&LogRange { from: 1e-6, to: 1e-1, per_decade: 4 }), 21);
}
