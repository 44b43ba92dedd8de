//! Campaigns on the user's packing files: a `[packings]` table in place of `n`, `seeds`,
//! `alpha`, `[prepare]` and `[packing]`.
//!
//! ```toml
//! version = 1
//! name = "mine"
//! [packings]
//! files = ["a.h5", "lammps/b.data"]   # relative to the campaign file; any format `convert` reads
//! [aqs]                               # no dphi grid: δφ is each file's
//! [step]
//! gamma = [1e-4]
//! ```
//!
//! Each file is read when the campaign is (so `plan` and `submit` refuse a missing or
//! unreadable one, naming it) and becomes one `import` job (`crate::protocol::import`) whose
//! key is that of its content hash (`crate::io::convert::content_hash`): an edited file is a
//! new job, and so are the measurements on it, while unchanged files keep their jobs. `submit`
//! stages every file's packing in the data directory ([`stage`]) before it adds a job. The
//! measurement tables take their grids without `dphi`; each job carries the file's `δφ` where
//! the file records one (else none) and, as its seed, the file's index in `files` (0-based),
//! so the analysis groups a campaign's files by their `δφ` (files without one form one group).
//! Templates are made at each file's `α` (its `N` sets the cost and memory estimates); a file
//! with `ε ≠ 1` is refused (the protocols measure in units of `ε`).

use super::{from_deserializer, with_inputs, Campaign, CampaignError, Check, MAX_JOBS};
use crate::engine::graph::{JobKind, JobParameters, Plan, Root};
use crate::io::convert::{content_hash, read_packing_any};
use crate::io::imported::stage as stage_packing;
use crate::io::text::Metadata;
use crate::io::PackingFile;
use crate::protocol::import::{ImportParameters, PackingsTable};
use crate::protocol::prepare::{PrepareParameters, PARTICLES};
use crate::protocol::table::Axis;
use crate::protocol::{Axes, CampaignRole};
use serde::Deserialize;
use std::any::Any;
use std::path::{Path, PathBuf};

/// Largest number of files in `[packings]`.
pub const MAX_FILES: usize = 100_000;

/// Top-level keys a campaign on packing files may not have (they set up training).
const TRAINING_KEYS: [&str; 5] = ["n", "seeds", "alpha", "prepare", "packing"];

/// One packing file of a campaign.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingSource {
    /// As `files` names it.
    pub written: String,
    /// Where it was read (relative to the campaign file's folder).
    pub path: PathBuf,
    /// Its content hash.
    pub content_hash: String,
    /// What it holds.
    pub packing: PackingFile,
}

/// The packing files of a campaign and the roots of its job graph, one per file.
#[derive(Clone, Debug, PartialEq)]
pub struct Packings {
    /// The files, in order.
    pub files: Vec<PackingSource>,
    /// Their import jobs and the measurements on them.
    pub roots: Vec<Root>,
}

impl Packings {
    /// The kinds of job it makes: import, and the measurements (with their implicit inputs).
    pub fn kinds(&self) -> Vec<JobKind> {
        let own: Vec<JobKind> = self.roots.iter().flat_map(|r| r.plans.iter().map(Plan::kind)).collect();
        JobKind::ALL.into_iter().filter(|k| *k == JobKind::Import || own.contains(k)).collect()
    }
}

/// Whether campaign `text` has a `[packings]` table (a file TOML cannot read: no).
pub(super) fn declares_packings(text: &str) -> bool {
    text.parse::<toml::Table>().is_ok_and(|t| t.contains_key("packings"))
}

macro_rules! packings_campaign {
    ($($name:ident $variant:ident: $p:ty),*) => {
        /// A campaign file with `[packings]` as written (serde layer): the top level but
        /// `n`, `seeds` and `alpha`, and every protocol's table.
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct RawPackingsCampaign {
            version: i64,
            name: String,
            $(
                $name: Option<<$p as CampaignRole>::Table>,
            )*
        }

        impl RawPackingsCampaign {
            /// The table of `kind`'s protocol, if the file has it.
            fn table(&self, kind: JobKind) -> Option<&dyn Any> {
                match kind {
                    $(JobKind::$variant => self.$name.as_ref().map(|t| t as &dyn Any)),*
                }
            }
        }
    };
}
crate::with_protocols!(packings_campaign);

/// The kinds whose jobs a campaign on packing files has from its files, not from a table.
const FROM_FILES: [JobKind; 3] = [JobKind::Prepare, JobKind::Packing, JobKind::Import];

/// The measurements' plans at `training`'s `N` and `α`, in the registry's order: those of
/// the file's tables and of their inputs up to the packing (a `[modes]` table's steps), their
/// grids without `δφ`.
fn plans(c: &Check, raw: &RawPackingsCampaign, training: &PrepareParameters) -> Result<Vec<Plan>, CampaignError> {
    let own = JobKind::ALL.into_iter().filter(|k| !FROM_FILES.contains(k) && raw.table(*k).is_some()).collect();
    let needed = with_inputs(own, &FROM_FILES);
    let mut plans = Vec::new();
    for kind in JobKind::ALL.into_iter().filter(|k| needed.contains(k)) {
        plans.push(c.protocol(kind, raw.table(kind), training, Axes::OFFSET)?);
    }
    Ok(plans)
}

/// Parses and validates a campaign on packing files: `text` as if read from `path`, its files
/// read relative to `path`'s folder.
pub(super) fn parse(text: &str, path: &Path) -> Result<Campaign, CampaignError> {
    let file = path.display().to_string();
    let c = Check { file: &file };
    let mut top = match text.parse::<toml::Table>() {
        Ok(top) => top,
        // (`declares_packings` parsed it)
        Err(e) => {
            let message = e.message().trim().to_string();
            return Err(CampaignError::Structure { file, field: "(syntax)".into(), message });
        }
    };
    measurement_tables(&c, &mut top)?;
    let raw: RawPackingsCampaign = from_deserializer(top, text, path)?;
    let name = super::checked_header(&c, raw.version, &raw.name)?;
    let table = raw.packings.as_ref().expect("a [packings] table");
    let files = read_files(&c, table, path.parent().unwrap_or(Path::new("")))?;
    let mut roots: Vec<Root> = Vec::new();
    for (index, f) in files.iter().enumerate() {
        let n = f.packing.configuration.len();
        let mut training = PrepareParameters::paper(n, 0, Vec::new());
        training.potential.alpha = f.packing.potential.alpha;
        let reuse = roots.iter().find(|r| same_training(r, n, f.packing.potential.alpha)).map(|r| r.plans.clone());
        let plans = match reuse {
            Some(p) => p,
            None => plans(&c, &raw, &training)?,
        };
        let parameters = JobParameters::Import(ImportParameters { content_hash: f.content_hash.clone(), n });
        roots.push(Root { seed: index as u64, dphi: f.packing.dphi, parameters, plans });
    }
    let first = roots.first().expect("at least one file");
    if !first.plans.iter().any(|p| p.count_on(without_offset(p.kind().axes())) > 0) {
        return c.fail("(protocols)", "none", "at least one of [aqs], [oscillatory], [step], [modes]");
    }
    let jobs: u64 = roots.iter().map(root_job_count).fold(0, u64::saturating_add);
    if jobs > MAX_JOBS {
        return c.fail("(grid size)", format!("{jobs} jobs"), &format!("at most {MAX_JOBS} jobs"));
    }
    let n = files.iter().map(|f| f.packing.configuration.len()).max().unwrap_or(0);
    Ok(Campaign {
        name,
        file: path.to_path_buf(),
        text: text.to_string(),
        seeds: (0..files.len() as u64).collect(),
        n,
        plans: first.plans.clone(),
        packings: Some(Packings { files, roots }),
    })
}

/// Refuses a key of training beside `[packings]` (one line naming it, before serde names it
/// an unknown field) and a δφ grid in a measurement table; gives each measurement table the
/// empty δφ grid that stands for "the file's own".
fn measurement_tables(c: &Check, top: &mut toml::Table) -> Result<(), CampaignError> {
    // a key of training: one line naming it, before serde names it an unknown field
    if let Some(key) = TRAINING_KEYS.iter().find(|k| top.contains_key(**k)) {
        return Err(CampaignError::Structure {
            file: c.file.to_string(),
            field: key.to_string(),
            message: "not with [packings]: the files give N, α and the samples (without [prepare], [packing])".into(),
        });
    }
    // the measurement tables have no δφ grid here: an empty one stands for it
    for (key, table) in top.iter_mut() {
        let offset =
            JobKind::ALL.iter().any(|k| k.as_str() == key && k.axes().has(Axis::Offset) && *k != JobKind::Packing);
        if let (true, Some(table)) = (offset, table.as_table_mut()) {
            if table.contains_key("dphi") {
                return Err(no_offset_grid(c, format!("{key}.dphi")));
            }
            table.insert("dphi".into(), toml::Value::Array(Vec::new()));
        }
    }
    Ok(())
}

/// Whether root `r` was planned at `n` particles and exponent `alpha` (its plans serve them).
fn same_training(r: &Root, n: usize, alpha: f64) -> bool {
    matches!(&r.parameters, JobParameters::Import(p) if p.n == n)
        && r.plans.iter().all(|p| plan_alpha(p).is_none_or(|a| a.to_bits() == alpha.to_bits()))
}

/// The `α` of a plan's template.
fn plan_alpha(p: &Plan) -> Option<f64> {
    let alpha = match &p.template.at(Default::default(), 0) {
        JobParameters::Aqs(q) => q.potential.alpha,
        JobParameters::Step(q) => q.potential.alpha,
        JobParameters::Oscillatory(q) => q.potential.alpha,
        JobParameters::Modes(q) => q.potential.alpha,
        _ => return None,
    };
    Some(alpha)
}

/// The refusal of a `dphi` grid in a campaign on packing files.
fn no_offset_grid(c: &Check, field: String) -> CampaignError {
    let message =
        "not with [packings]: δφ is each file's (a packing file's `dphi`, e.g. from `jamrheo convert --dphi`)";
    CampaignError::Structure { file: c.file.to_string(), field, message: message.into() }
}

fn without_offset(a: Axes) -> Axes {
    a.without(Axis::Offset)
}

/// An upper bound on the jobs of one root: its import job, and per plan its points and, for
/// each, one job of each kind up its chain of inputs below the packing.
fn root_job_count(r: &Root) -> u64 {
    r.plans.iter().fold(1u64, |total, plan| {
        let mut jobs = plan.count_on(without_offset(plan.kind().axes()));
        let mut input = plan.kind().input();
        while let Some(i) = input.filter(|i| *i != JobKind::Packing) {
            jobs = jobs.saturating_add(plan.count_on(without_offset(i.axes())));
            input = i.input();
        }
        total.saturating_add(jobs)
    })
}

/// The files of `[packings]`, read relative to `dir`: each one a packing of `N` within range
/// and `ε = 1`, each content once.
fn read_files(c: &Check, table: &PackingsTable, dir: &Path) -> Result<Vec<PackingSource>, CampaignError> {
    if table.files.is_empty() || table.files.len() > MAX_FILES {
        return c.fail("packings.files", format!("{} files", table.files.len()), &format!("1 … {MAX_FILES} files"));
    }
    let mut out: Vec<PackingSource> = Vec::new();
    for (i, written) in table.files.iter().enumerate() {
        let field = format!("packings.files[{i}]");
        let path = dir.join(written);
        let packing = read_packing_any(&path, None, &Metadata::default()).map_err(|e| CampaignError::Structure {
            file: c.file.to_string(),
            field: field.clone(),
            message: format!("{written:?}: {}", one_line(&e.to_string())),
        })?;
        let n = packing.configuration.len();
        PARTICLES.check(&format!("{field} ({written}): N"), n as u64).map_err(|e| c.parameter(e))?;
        if packing.potential.epsilon != 1.0 {
            return c.fail(
                &format!("{field} ({written}): epsilon"),
                packing.potential.epsilon,
                "1 (the protocols measure in units of ε)",
            );
        }
        let hash = content_hash(&packing);
        if let Some(twin) = out.iter().find(|f| f.content_hash == hash) {
            return c.fail(
                &field,
                format!("{written:?}"),
                &format!("each packing once ({:?} holds the same)", twin.written),
            );
        }
        out.push(PackingSource { written: written.clone(), path, content_hash: hash, packing });
    }
    Ok(out)
}

fn one_line(s: &str) -> String {
    s.lines().map(str::trim).collect::<Vec<_>>().join(" ")
}

/// Stages the packing of every file of campaign `c` (if it has `[packings]`) in data
/// directory `data` (`packings/<content hash>.h5`, `crate::io::imported`), so its import jobs
/// read them there whatever becomes of the user's files. A file already staged is kept.
pub fn stage(c: &Campaign, data: &Path) -> Result<Vec<PathBuf>, crate::io::PackingError> {
    let Some(p) = &c.packings else { return Ok(Vec::new()) };
    p.files.iter().map(|f| stage_packing(data, &f.packing)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::graph::{expand, job_key, JobSpec};
    use crate::io::text::Frame;
    use crate::io::{lammps, write_packing};
    use crate::kernel::{Mixture, SoftSpherePotential};

    fn packing(n: usize, seed: u64, alpha: f64, dphi: Option<f64>) -> PackingFile {
        PackingFile {
            configuration: crate::random::random_configuration(n, &Mixture::default(), 0.85, seed),
            potential: SoftSpherePotential { alpha, epsilon: 1.0 },
            phi_j: None,
            dphi,
            seed: None,
            observables: None,
            parameters: Default::default(),
        }
    }

    const HEAD: &str = "version = 1\nname = \"mine\"\n[packings]\nfiles = [\"a.h5\", \"b.data\"]\n";
    const TABLES: &str = "[aqs]\ngamma_max = 1e-3\n[modes]\ngamma = [1e-3]\n";

    fn setup(dir: &Path, a: &PackingFile) -> PathBuf {
        write_packing(&dir.join("a.h5"), a).unwrap();
        lammps::write_lammps(&dir.join("b.data"), &Frame::from_packing(&packing(20, 2, 2.5, None))).unwrap();
        dir.join("mine.toml")
    }

    fn jobs(dir: &Path, text: &str) -> Vec<JobSpec> {
        expand(&super::super::parse(text, &dir.join("mine.toml")).unwrap())
    }

    #[test]
    fn each_file_is_an_import_job_keyed_by_its_content_and_the_root_of_its_measurements() {
        let dir = tempfile::tempdir().unwrap();
        let a = packing(16, 1, 2.0, Some(1e-3));
        setup(dir.path(), &a);
        let text = format!("{HEAD}{TABLES}");
        let c = super::super::parse(&text, &dir.path().join("mine.toml")).unwrap();
        assert_eq!(c.seeds, vec![0, 1]);
        assert_eq!(c.n, 20, "the largest file's N");
        assert_eq!(c.kinds(), [JobKind::Aqs, JobKind::Step, JobKind::Modes, JobKind::Import]);
        let j = expand(&c);
        let kinds: Vec<JobKind> = j.iter().map(|j| j.kind).collect();
        use JobKind::*;
        assert_eq!(kinds, [Import, Aqs, Step, Modes, Import, Aqs, Step, Modes], "per file: its import first");
        let import = job_key(Import, &format!("{{\"content_hash\":\"{}\",\"n\":16}}", content_hash(&a)), &[]);
        assert_eq!(j[0].key, import);
        assert_eq!((j[0].seed, j[4].seed), (0, 1), "the file's index");
        assert_eq!(j[1].inputs, std::slice::from_ref(&import), "aqs starts from the import");
        assert_eq!(j[2].inputs, [import], "so does step");
        assert_eq!(j[3].inputs, [j[2].key.clone()], "modes from its step");
        assert_eq!([j[1].point.dphi, j[2].point.dphi, j[3].point.dphi], [Some(1e-3); 3], "a's δφ");
        assert_eq!([j[5].point.dphi, j[6].point.dphi, j[7].point.dphi], [None; 3], "b records none");
        assert_eq!((j[2].point.gamma, j[3].point.gamma), (Some(1e-3), Some(1e-3)));
        assert!(
            j[1].parameters.contains("\"alpha\":2.0") && j[5].parameters.contains("\"alpha\":2.5"),
            "each file's α"
        );
        assert_eq!(jobs(dir.path(), &text), j, "deterministic");

        // the same packing in another format, relabelled: the same jobs (seed and δφ aside)
        let relabelled = PackingFile { dphi: Some(5e-2), ..a.clone() };
        std::fs::remove_file(dir.path().join("a.h5")).unwrap();
        lammps::write_lammps(&dir.path().join("a.data"), &Frame::from_packing(&relabelled)).unwrap();
        let same = jobs(dir.path(), &text.replace("a.h5", "a.data"));
        let keys = |j: &[JobSpec]| j.iter().map(|j| j.key.clone()).collect::<Vec<_>>();
        assert_eq!(keys(&same), keys(&j));
        // one coordinate one ulp away: a's four jobs are new, b's are not
        let mut moved = a;
        let x = &mut moved.configuration.positions[0][1];
        *x = f64::from_bits(x.to_bits() + 1);
        write_packing(&dir.path().join("a.h5"), &moved).unwrap();
        let edited = keys(&jobs(dir.path(), &text));
        assert!(edited[..4].iter().all(|k| !keys(&j).contains(k)), "a's jobs are new");
        assert_eq!(edited[4..], keys(&j)[4..], "b's are the same");
    }

    #[test]
    fn a_missing_file_a_training_key_a_dphi_grid_another_epsilon_or_a_twin_is_one_line_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        setup(dir.path(), &packing(16, 1, 2.0, None));
        let refused = |text: String| {
            let e = super::super::parse(&text, &dir.path().join("mine.toml")).unwrap_err().to_string();
            assert_eq!(e.lines().count(), 1, "{e}");
            assert!(e.contains("mine.toml: field `"), "{e}");
            e
        };
        let e = refused(format!("{HEAD}{TABLES}").replace("b.data", "gone.data"));
        assert!(e.contains("`packings.files[1]`") && e.contains("gone.data") && e.contains("no such file"), "{e}");
        for key in ["n = 16", "alpha = 2.0", "seeds = [1]"] {
            let e = refused(format!("{HEAD}{TABLES}").replacen("[packings]", &format!("{key}\n[packings]"), 1));
            let name = key.split(' ').next().unwrap();
            assert!(e.contains(&format!("field `{name}`: not with [packings]")), "{e}");
        }
        let e = refused(format!("{HEAD}{TABLES}[prepare]\nphi_start = 0.8\n"));
        assert!(e.contains("field `prepare`: not with [packings]"), "{e}");
        let e = refused(format!("{HEAD}[aqs]\ndphi = [1e-3]\n"));
        assert!(e.contains("field `aqs.dphi`: not with [packings]"), "{e}");
        let e = refused(format!("{HEAD}[step]\ngamma = [1e-3]\ndt = 9.0\n"));
        assert!(e.contains("`step.dt`"), "the protocols' own ranges: {e}");
        let e = refused(HEAD.replace("b.data", "a.h5") + TABLES);
        assert!(e.contains("each packing once"), "{e}");
        write_packing(
            &dir.path().join("a.h5"),
            &PackingFile { potential: SoftSpherePotential { alpha: 2.0, epsilon: 2.0 }, ..packing(16, 1, 2.0, None) },
        )
        .unwrap();
        let e = refused(format!("{HEAD}{TABLES}"));
        assert!(e.contains("packings.files[0] (a.h5): epsilon") && e.contains("= 2"), "{e}");
        let e = refused(HEAD.replace("\"a.h5\", ", ""));
        assert!(e.contains("(protocols)"), "a campaign measures something: {e}");
    }
}
