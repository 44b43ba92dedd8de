//! `jamrheo slurm render | submit CAMPAIGN --db postgres://… --data DIR`: a Slurm job array of
//! workers for one campaign; `--store shard --shards DIR`: one task per node-local SQLite shard
//! (script: src/engine/slurm.rs; docs/CLUSTER.md).

use super::db::{self, DbArgs};
use anyhow::{bail, Context, Result};
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::graph::memory_estimate;
use jamrheo::engine::slurm::{self, ArrayJob, Mode, ShardArray, DEFAULT_MAX_ARRAY_SIZE};
use jamrheo::engine::store::Location;
use std::path::{Path, PathBuf};

/// `jamrheo slurm …`.
#[derive(clap::Subcommand, Debug)]
pub enum SlurmCommand {
    /// Write the sbatch job-array script of a campaign (nothing is submitted).
    Render(RenderArgs),
    /// Submit the campaign to the store, write the script and sbatch every array; the Slurm
    /// job ids are recorded in the store.
    Submit(RenderArgs),
}

/// Where the array's jobs live (`--store`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreMode {
    /// Every task works against the shared PostgreSQL store (`--db postgres://…`).
    Postgres,
    /// Task i works shard-<i>.db of `--shards` on node-local storage and copies it back.
    Shard,
}

/// Flags of `slurm render` and `slurm submit`.
#[derive(clap::Args, Clone, Debug)]
pub struct RenderArgs {
    /// Campaign file (TOML).
    pub campaign: PathBuf,
    #[command(flatten)]
    pub db: DbArgs,
    /// Array tasks (workers) in all, 1 … 1000000 (default: the campaign's jobs, at most 100).
    #[arg(long)]
    pub tasks: Option<usize>,
    /// CPUs (kernel threads) per task, 1 … 1024.
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: u32,
    /// Walltime of a task, [D-]HH:MM:SS.
    #[arg(long, default_value = "24:00:00")]
    pub time: String,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm account.
    #[arg(long)]
    pub account: Option<String>,
    /// Slurm quality of service.
    #[arg(long)]
    pub qos: Option<String>,
    /// Slurm node features (`--constraint`, with Slurm's `&`, `|`, `[…]`, `*N`).
    #[arg(long)]
    pub constraint: Option<String>,
    /// Memory of a task (`64G`, `3500M`; powers of 1024); default: derived from the memory
    /// estimate of the jobs the tasks run (docs/CLUSTER.md).
    #[arg(long)]
    pub mem: Option<String>,
    /// File of shell lines (`module load hdf5`, …) run after the #SBATCH header, before the worker.
    #[arg(long, value_name = "FILE")]
    pub preamble: Option<PathBuf>,
    /// Where the jobs live: one shared PostgreSQL store, or node-local SQLite shards.
    #[arg(long = "store", value_enum, default_value_t = StoreMode::Postgres)]
    pub store: StoreMode,
    /// With `--store shard`: the directory of `jamrheo shard split --out`.
    #[arg(long, default_value = "shards")]
    pub shards: PathBuf,
    /// With `--store shard`: node-local directory the tasks work in (default: `$TMPDIR`, else /tmp).
    #[arg(long)]
    pub scratch: Option<PathBuf>,
    /// The cluster's MaxArraySize (`scontrol show config`); larger arrays are split.
    #[arg(long, default_value_t = DEFAULT_MAX_ARRAY_SIZE)]
    pub max_array_size: usize,
    /// Tasks of one array running at once (`--array=…%N`).
    #[arg(long)]
    pub throttle: Option<usize>,
    /// Seconds before the walltime after which a task claims no new job (≥ 300: USR1 comes
    /// 300 s before the end and checkpoints the running jobs).
    #[arg(long, default_value_t = 600)]
    pub margin: u64,
    /// Script to write (default: `<campaign name>.sbatch`).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Directory of the task logs (default: `slurm-logs/` beside the script).
    #[arg(long)]
    pub log_dir: Option<PathBuf>,
    /// Turn HDF5 file locking off even if the data directory does not look shared.
    #[arg(long)]
    pub shared_fs: bool,
    #[command(flatten)]
    pub memory: super::submit::MemoryArgs,
    #[command(flatten)]
    pub revise: super::submit::ReviseArgs,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    Ok(if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir()?.join(p) })
}

/// Validates every flag and builds the array job (nothing written).
/// The validated pieces of a render: the campaign, its jobs (PostgreSQL; the shards hold theirs),
/// the count of jobs the tasks will run, the array job and the script's path.
struct Rendered {
    campaign: campaign::Campaign,
    jobs: Vec<graph::JobSpec>,
    count: usize,
    job: ArrayJob,
    out: PathBuf,
}

/// What the tasks run: the mode, the number of tasks, the jobs (PostgreSQL; the shards hold
/// theirs), how many, and the largest memory estimate of one.
fn tasks(a: &RenderArgs, c: &campaign::Campaign) -> Result<(Mode, usize, Vec<graph::JobSpec>, usize, u64)> {
    Ok(match a.store {
        StoreMode::Postgres => {
            let jobs = graph::expand(c);
            let largest = slurm::largest_pending_estimate(
                jobs.iter().map(|j| (j.kind, j.key.as_str(), j.parameters.as_str(), j.inputs.as_slice(), true)),
            );
            let (tasks, count) = (a.tasks.unwrap_or_else(|| jobs.len().clamp(1, 100)), jobs.len());
            (Mode::Postgres, tasks, jobs, count, largest)
        }
        StoreMode::Shard => {
            let dir = absolute(&a.shards)?;
            let rt = db::runtime()?;
            let shards = rt.block_on(slurm::read_shards(&dir))?;
            // a shard without pending jobs still gets its task (it exits at once); the campaign's
            // own bound covers an empty set
            let largest = match shards.pending {
                0 => c.kinds().into_iter().map(|k| memory_estimate(k, c.n)).max().unwrap_or(0),
                _ => shards.largest_job,
            };
            let n = shards.indices.len();
            let scratch = a.scratch.clone();
            let mode = Mode::Shard(ShardArray { dir, indices: shards.indices, scratch });
            (mode, a.tasks.unwrap_or(n), Vec::new(), shards.pending, largest)
        }
    })
}

/// The store the tasks' workers use: the PostgreSQL URL; with shards, the main store (for the
/// merge command of the script's header).
fn store_url(a: &RenderArgs) -> Result<String> {
    Ok(match (a.store, &a.db.db) {
        (StoreMode::Postgres, Location::Postgres(url)) => url.clone(),
        (StoreMode::Postgres, Location::Sqlite(_)) => bail!(
            "--db = {:?}: a Slurm array runs workers on many nodes and needs a postgres:// database \
             (SQLite must not be shared between nodes; for node-local SQLite shards see `--store shard`)",
            a.db.display()
        ),
        (StoreMode::Shard, Location::Sqlite(p)) => absolute(p)?.display().to_string(),
        (StoreMode::Shard, Location::Postgres(url)) => url.clone(),
    })
}

fn array_job(a: &RenderArgs) -> Result<Rendered> {
    let url = store_url(a)?;
    if a.store == StoreMode::Postgres && a.scratch.is_some() {
        bail!("--scratch is for --store shard only (allowed: leave it out, or add --store shard)");
    }
    let c = campaign::load(&a.campaign)?;
    c.check_memory(&campaign::MemoryLimit::resolve(a.memory.memory_limit.as_deref())?)?;
    let time = slurm::parse_walltime(&a.time)?;
    let explicit_mem = a.mem.as_deref().map(slurm::parse_mem).transpose()?;
    let preamble = a.preamble.as_deref().map(slurm::read_preamble).transpose()?;
    let data = absolute(&a.db.data_dir()?)?;
    let (mode, tasks, jobs, count, largest_job) = tasks(a, &c)?;
    let out = absolute(&a.out.clone().unwrap_or_else(|| PathBuf::from(format!("{}.sbatch", c.name))))?;
    let log_dir = match &a.log_dir {
        Some(d) => absolute(d)?,
        None => out.parent().unwrap_or(Path::new("/")).join("slurm-logs"),
    };
    let binary = std::env::current_exe().context("locating the jamrheo binary")?;
    let job = ArrayJob {
        campaign: c.name.clone(),
        db: url.clone(),
        shared_fs: a.shared_fs || slurm::on_shared_file_system(&data),
        data,
        binary,
        tasks,
        cpus_per_task: a.cpus_per_task,
        time,
        margin: a.margin,
        partition: a.partition.clone(),
        account: a.account.clone(),
        qos: a.qos.clone(),
        constraint: a.constraint.clone(),
        mem: explicit_mem.unwrap_or_else(|| slurm::derived_mem(largest_job, a.cpus_per_task)),
        preamble,
        mode,
        max_array_size: a.max_array_size,
        throttle: a.throttle,
        log_dir,
    };
    job.validate()?;
    Ok(Rendered { campaign: c, jobs, count, job, out })
}

fn write(job: &ArrayJob, out: &Path) -> Result<()> {
    std::fs::create_dir_all(&job.log_dir).with_context(|| format!("creating {}", job.log_dir.display()))?;
    slurm::write_script(out, &job.render())?;
    Ok(())
}

/// The line `render` prints.
fn summary(job: &ArrayJob, jobs: usize, out: &Path) -> String {
    let what = match job.mode {
        Mode::Postgres => format!("{jobs} jobs"),
        Mode::Shard(_) => format!("{jobs} pending jobs in {} shards", job.tasks),
    };
    format!(
        "{}: {} tasks × {} CPUs, {} MiB each, for {what}, arrays {}",
        out.display(),
        job.tasks,
        job.cpus_per_task,
        job.mem.mib,
        job.chunks().join(" ")
    )
}

/// `jamrheo slurm render`.
pub fn render(a: &RenderArgs) -> Result<()> {
    let Rendered { job, count, out, .. } = array_job(a)?;
    write(&job, &out)?;
    println!("{}", summary(&job, count, &out));
    Ok(())
}

/// `jamrheo slurm submit`.
pub fn submit(a: &RenderArgs) -> Result<()> {
    let Rendered { campaign: c, jobs, count, job, out } = array_job(a)?;
    let sbatch = slurm::find_sbatch().ok_or(slurm::SlurmError::NoSbatch)?;
    if let Mode::Shard(_) = job.mode {
        // the shards hold the jobs already (`shard split`); nothing goes to the main store
        write(&job, &out)?;
        println!("{}", summary(&job, count, &out));
        for spec in job.chunks() {
            let id = slurm::sbatch(&sbatch, &out, &spec)?;
            println!("submitted array {spec} as Slurm job {id}");
        }
        return Ok(());
    }
    // a campaign on packing files: its packings staged where the array's workers read them
    jamrheo::engine::campaign::packings::stage(&c, &job.data)?;
    let rt = db::runtime()?;
    let store = a.db.open(&rt, super::db::Access::Existing)?;
    let report = rt.block_on(store.submit_as(&c, &jobs, a.revise.revise()))?;
    println!("{}", super::submit::report_line(&report));
    write(&job, &out)?;
    std::fs::create_dir_all(&job.data).with_context(|| format!("creating {}", job.data.display()))?;
    for spec in job.chunks() {
        let id = slurm::sbatch(&sbatch, &out, &spec)?;
        rt.block_on(store.record_slurm_job(&c.name, &id, &spec, &out.display().to_string()))?;
        println!("submitted array {spec} as Slurm job {id}");
    }
    rt.block_on(store.close());
    Ok(())
}

/// Dispatch.
pub fn run(cmd: &SlurmCommand) -> Result<()> {
    match cmd {
        SlurmCommand::Render(a) => render(a),
        SlurmCommand::Submit(a) => submit(a),
    }
}
