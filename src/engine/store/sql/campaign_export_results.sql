SELECT r.job_id, r.name, r.value
FROM results r
JOIN jobs j ON j.id = r.job_id
JOIN campaign_jobs cj ON cj.job_key = j.key
JOIN campaigns c ON c.id = cj.campaign_id
WHERE c.name = $1
