INSERT INTO job_deps (job_key, dep_key)
{values}
ON CONFLICT DO NOTHING
