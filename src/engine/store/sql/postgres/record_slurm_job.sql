INSERT INTO slurm_jobs (campaign, slurm_job_id, array_spec, script, submitted_at) VALUES ($1, $2, $3, $4, $5)
