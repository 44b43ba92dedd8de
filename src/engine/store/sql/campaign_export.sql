SELECT j.id, j.key, j.kind, j.seed, {j_grid}, j.state, j.result_path
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.key = cj.job_key
WHERE c.name = $1
ORDER BY j.id
