SELECT j.state, count(*) AS jobs
FROM superseded_jobs s
JOIN jobs j ON j.key = s.job_key
WHERE s.campaign_id = $1
GROUP BY j.state
