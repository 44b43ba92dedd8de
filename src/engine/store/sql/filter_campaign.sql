key IN (SELECT job_key FROM campaign_jobs WHERE campaign_id = (SELECT id FROM campaigns WHERE name = $1))
