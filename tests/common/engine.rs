//! Real `jamrheo` processes on a job database of either backend: the commands, the exact
//! outcome of a run (per job: state, scalars and result-file contents as bits), a reference
//! run on SQLite.

use super::postgres::Backend;
use jamrheo::engine::store::open_store;
use jamrheo::io::{read_packing, read_results, ParameterValue};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

pub use super::BIN;

pub fn campaign(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/campaigns").join(name)
}

/// A job database of either backend and its data directory.
pub struct Db {
    pub url: String,
    pub data: PathBuf,
}

impl Db {
    pub fn new(b: Backend, dir: &Path, name: &str) -> Db {
        let url = b.new_db(dir, name);
        Db { url, data: dir.join(format!("{name}.data")) }
    }
}

pub fn cmd(db: &Db, args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args)
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .env("JAMRHEO_DB", &db.url)
        .env("JAMRHEO_DATA", &db.data)
        .env("JAMRHEO_CHECKPOINT_INTERVAL", "0.05")
        .env("JAMRHEO_LEASE_TTL", "6")
        .env("JAMRHEO_MAX_CRASHES", "1000");
    c
}

pub fn submit(db: &Db, file: &str) {
    let o = cmd(db, &["submit", campaign(file).to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

pub fn spawn_work(db: &Db, threads: &str, log: &Path) -> Child {
    let f = std::fs::File::create(log).unwrap();
    cmd(db, &["work", "--threads", threads]).stdout(Stdio::null()).stderr(f).spawn().unwrap()
}

pub fn work_to_end(db: &Db, threads: &str) -> String {
    let o = cmd(db, &["work", "--threads", threads]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

pub fn block<T>(f: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap().block_on(f)
}

/// Everything a run produced, as exact bits: per job key its state, scalars, and file content.
#[derive(Debug, PartialEq)]
pub struct Outcome {
    pub states: BTreeMap<String, String>,
    pub scalars: BTreeMap<String, Vec<(String, u64)>>,
    pub files: BTreeMap<String, Vec<(String, Vec<u64>)>>,
}

pub fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

pub fn outcome(db: &Db) -> Outcome {
    let data = db.data.clone();
    block(async {
        let s = open_store(&db.url).await.unwrap();
        let mut states = BTreeMap::new();
        let mut files = BTreeMap::new();
        for j in s.jobs().await.unwrap() {
            let key = j.key;
            states.insert(key.clone(), j.state.to_string());
            let Some(path) = j.result_path else { continue };
            let path = data.join(path);
            let mut content = Vec::new();
            // the packings' and the imports' results are packing files
            if matches!(j.kind.as_str(), "packing" | "import") {
                let p = read_packing(&path).unwrap();
                let flat: Vec<f64> = p.configuration.positions.iter().flat_map(|q| [q[0], q[1]]).collect();
                content.push(("positions".into(), bits(&flat)));
                content.push(("diameters".into(), bits(&p.configuration.diameters)));
                content.push((
                    "box".into(),
                    bits(&[p.configuration.cell.length(), p.configuration.cell.strain(), p.phi_j.unwrap_or(f64::NAN)]),
                ));
            } else {
                let r = read_results(&path).unwrap();
                for (k, v) in &r.attributes {
                    if let ParameterValue::Number(x) = v {
                        content.push((format!("attr {k}"), bits(&[*x])));
                    }
                }
                for (k, v) in &r.series {
                    content.push((format!("series {k}"), bits(v)));
                }
                for (k, c) in &r.configurations {
                    let flat: Vec<f64> = c.positions.iter().flat_map(|q| [q[0], q[1]]).collect();
                    content.push((format!("configuration {k}"), bits(&flat)));
                }
            }
            files.insert(key, content);
        }
        let mut scalars: BTreeMap<String, Vec<(String, u64)>> = BTreeMap::new();
        for r in s.all_results().await.unwrap() {
            scalars.entry(r.key).or_default().push((r.name, r.value.to_bits()));
        }
        s.close().await;
        Outcome { states, scalars, files }
    })
}

/// (job key → events) of a database.
pub fn events(db: &Db) -> HashMap<String, Vec<(String, Option<String>)>> {
    block(async {
        let s = open_store(&db.url).await.unwrap();
        let mut m: HashMap<String, Vec<(String, Option<String>)>> = HashMap::new();
        for e in s.events().await.unwrap() {
            m.entry(e.key).or_default().push((e.event, e.worker));
        }
        s.close().await;
        m
    })
}

pub fn reference(dir: &Path, file: &str) -> Outcome {
    let db = Db::new(Backend::Sqlite, dir, "reference");
    submit(&db, file);
    work_to_end(&db, "2");
    let o = outcome(&db);
    assert!(o.states.values().all(|s| s == "succeeded"), "{:?}", o.states);
    o
}
