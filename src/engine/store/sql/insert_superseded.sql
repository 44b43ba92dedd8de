INSERT INTO superseded_jobs (campaign_id, job_key, revision)
{values}
ON CONFLICT (campaign_id, job_key) DO UPDATE SET revision = excluded.revision
