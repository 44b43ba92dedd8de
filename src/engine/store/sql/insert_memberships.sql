INSERT INTO campaign_jobs (campaign_id, job_key)
{values}
ON CONFLICT DO NOTHING
