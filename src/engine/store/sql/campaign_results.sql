SELECT j.kind, j.seed, {j_grid}, r.name, r.value
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.key = cj.job_key
JOIN results r ON r.job_id = j.id
WHERE c.name = $1 AND j.state = 'succeeded'
ORDER BY j.id, r.name
