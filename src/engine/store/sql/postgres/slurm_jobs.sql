SELECT slurm_job_id, array_spec FROM slurm_jobs WHERE campaign = $1 ORDER BY id
