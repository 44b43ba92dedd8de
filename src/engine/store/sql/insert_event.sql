INSERT INTO job_events (job_id, event, worker, at, detail) VALUES ($1, $2, $3, $4, $5)
