INSERT INTO job_deps (job_key, dep_key) VALUES ($1, $2) ON CONFLICT DO NOTHING
