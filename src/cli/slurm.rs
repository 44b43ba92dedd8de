//! `jamrheo slurm render | submit CAMPAIGN --db postgres://… --data DIR`: a Slurm job array of
//! workers for one campaign (script: src/engine/slurm.rs; docs/CLUSTER.md).

use super::db::{self, DbArgs};
use anyhow::{bail, Context, Result};
use jamrheo::engine::campaign;
use jamrheo::engine::graph;
use jamrheo::engine::slurm::{self, ArrayJob, DEFAULT_MAX_ARRAY_SIZE};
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
fn array_job(a: &RenderArgs) -> Result<(campaign::Campaign, Vec<graph::JobSpec>, ArrayJob, PathBuf)> {
    let Location::Postgres(url) = &a.db.db else {
        bail!(
            "--db = {:?}: a Slurm array runs workers on many nodes and needs a postgres:// database \
             (SQLite must not be shared between nodes; for node-local SQLite see `jamrheo shard split`)",
            a.db.display()
        );
    };
    let c = campaign::load(&a.campaign)?;
    c.check_memory(&campaign::MemoryLimit::resolve(a.memory.memory_limit.as_deref())?)?;
    let jobs = graph::expand(&c);
    let data = absolute(&a.db.data_dir()?)?;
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
        tasks: a.tasks.unwrap_or_else(|| jobs.len().clamp(1, 100)),
        cpus_per_task: a.cpus_per_task,
        time: slurm::parse_walltime(&a.time)?,
        margin: a.margin,
        partition: a.partition.clone(),
        account: a.account.clone(),
        max_array_size: a.max_array_size,
        throttle: a.throttle,
        log_dir,
    };
    job.validate()?;
    Ok((c, jobs, job, out))
}

fn write(job: &ArrayJob, out: &Path) -> Result<()> {
    std::fs::create_dir_all(&job.log_dir).with_context(|| format!("creating {}", job.log_dir.display()))?;
    slurm::write_script(out, &job.render())?;
    Ok(())
}

/// `jamrheo slurm render`.
pub fn render(a: &RenderArgs) -> Result<()> {
    let (_, jobs, job, out) = array_job(a)?;
    write(&job, &out)?;
    println!(
        "{}: {} tasks × {} CPUs for {} jobs, arrays {}",
        out.display(),
        job.tasks,
        job.cpus_per_task,
        jobs.len(),
        job.chunks().join(" ")
    );
    Ok(())
}

/// `jamrheo slurm submit`.
pub fn submit(a: &RenderArgs) -> Result<()> {
    let (c, jobs, job, out) = array_job(a)?;
    let sbatch = slurm::find_sbatch().ok_or(slurm::SlurmError::NoSbatch)?;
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
