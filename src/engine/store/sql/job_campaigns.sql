SELECT c.name, c.revision
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
WHERE cj.job_key = $1
ORDER BY c.name
