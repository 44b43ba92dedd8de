DELETE FROM superseded_jobs
WHERE campaign_id = $1
  AND job_key IN (SELECT job_key FROM campaign_jobs WHERE campaign_id = $1)
