SELECT cj.job_key AS key, j.kind, j.state
FROM campaign_jobs cj
JOIN jobs j ON j.key = cj.job_key
WHERE cj.campaign_id = $1
