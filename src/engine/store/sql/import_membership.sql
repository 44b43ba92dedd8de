INSERT INTO campaign_jobs (campaign_id, job_key) SELECT id, $2 FROM campaigns WHERE name = $1
ON CONFLICT DO NOTHING
