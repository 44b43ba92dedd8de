//! The grid's coordinates have one type, `protocol::GridPoint`, and each quantity one name
//! (docs/architecture.md, "The grid: one coordinate type, one name per quantity"): a struct
//! outside `src/protocol` that spells `dphi`, `omega` or `gamma` as a field of its own is
//! either one of the few listed here, with the reason it is not a grid point, or a grid point
//! that should be a `GridPoint`.

use std::path::{Path, PathBuf};

/// The fields named by a grid axis outside `src/protocol`, and why each is not a `GridPoint`.
const ALLOWED: [(&str, &str, &str); 15] = [
    // where a job sits: the figures' selection, three flags that build a GridPoint
    ("src/cli/plot.rs", "dphi", "the flag --dphi of the figures' selection"),
    ("src/cli/plot.rs", "omega", "the flag --omega of the figures' selection"),
    ("src/cli/plot.rs", "gamma", "the flag --amplitude of the figures' selection"),
    // the quantity itself, not a place in a grid
    ("src/cli/prepare.rs", "dphi", "the offsets a standalone training writes packings at"),
    ("src/cli/oscillatory.rs", "omega", "the flag --omega of one standalone run"),
    ("src/cli/oscillatory.rs", "gamma", "the flag --amplitude of one standalone run"),
    ("src/cli/modes.rs", "omega", "the frequencies of the harmonic moduli"),
    ("src/cli/convert.rs", "dphi", "a packing file's metadata, overridden"),
    ("src/main.rs", "gamma", "the flag --strain of one standalone run"),
    ("src/io/text.rs", "dphi", "a packing file's metadata"),
    ("src/io/packing.rs", "dphi", "a packing file's metadata"),
    ("src/kernel/overdamped.rs", "gamma", "the oscillation's amplitude in the kernel's drive"),
    ("src/kernel/overdamped.rs", "omega", "the oscillation's frequency in the kernel's drive"),
    ("src/engine/cost.rs", "dphi", "the cost model's scale of a job"),
    ("src/engine/graph.rs", "dphi", "the δφ a user's packing file records (a [packings] root)"),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `(file, field)` of every declaration `[pub] dphi|omega|gamma: <f64, Option<f64>,
/// Vec<f64> or Grid>,` alone on its line (a struct's field, or a variant's; not a function's
/// parameter) outside `src/protocol`.
fn axis_fields() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(root).unwrap().to_str().unwrap().replace('\\', "/");
        if rel.starts_with("src/protocol/") {
            continue;
        }
        // a function's parameters, one per line, are not fields
        let mut in_signature = false;
        for line in std::fs::read_to_string(&f).unwrap().lines() {
            let t = line.trim();
            if t.contains("fn ") && t.ends_with('(') {
                in_signature = true;
            }
            if in_signature {
                in_signature = !t.starts_with(')');
                continue;
            }
            let t = t.strip_prefix("pub(crate) ").or_else(|| t.strip_prefix("pub ")).unwrap_or(t);
            let Some((name, ty)) = t.split_once(':') else { continue };
            let ty = ty.trim();
            let typed = ["f64,", "Option<f64>,", "Vec<f64>,", "Grid,"].contains(&ty);
            if typed && ["dphi", "omega", "gamma"].contains(&name.trim()) {
                out.push((rel.clone(), name.trim().to_string()));
            }
        }
    }
    out
}

#[test]
fn one_grid_point_type() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let defining: Vec<&PathBuf> = files
        .iter()
        .filter(|f| std::fs::read_to_string(f).unwrap().contains(&format!("struct {}", "GridPoint")))
        .collect();
    assert_eq!(defining.len(), 1, "one GridPoint: {defining:?}");
    assert!(defining[0].ends_with("src/protocol/grid.rs"));
}

#[test]
fn no_loose_grid_coordinates_outside_the_protocol_layer() {
    let found = axis_fields();
    for (file, field) in &found {
        assert!(
            ALLOWED.iter().any(|(f, n, _)| f == file && n == field),
            "{file}: a field `{field}` of its own; a place in the grid is a protocol::GridPoint"
        );
    }
    for (file, field, why) in ALLOWED {
        assert!(
            found.iter().any(|(f, n)| f == file && n == field),
            "{file}: `{field}` ({why}) is gone: take it off the list"
        );
    }
    let grid_points = ALLOWED.iter().filter(|a| a.2.contains("selection")).count();
    assert!(grid_points <= 3, "at most 3 loose grid coordinates (the plot's flags)");
}

/// The two diffs docs/architecture.md shows (a fourth axis, a copied protocol) still apply to
/// this tree, with the file counts it states: 6 files for an axis, 4 for a protocol (skipped,
/// saying so, outside a git checkout).
#[test]
fn the_documented_diffs_of_a_new_axis_and_a_new_protocol_apply_with_their_file_counts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join(".git").exists() {
        return eprintln!("skipped: not a git checkout");
    }
    for (diff, files) in [("docs/adding-an-axis.diff", 6), ("docs/adding-a-protocol.diff", 4)] {
        let text = std::fs::read_to_string(root.join(diff)).unwrap();
        assert_eq!(
            text.matches("\ndiff --git ").count() + usize::from(text.starts_with("diff --git ")),
            files,
            "{diff}"
        );
        let o =
            std::process::Command::new("git").arg("-C").arg(root).args(["apply", "--check", diff]).output().unwrap();
        assert!(o.status.success(), "{diff} no longer applies: {}", String::from_utf8_lossy(&o.stderr));
    }
}
