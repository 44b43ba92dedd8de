SELECT j.id, j.kind, j.seed, {j_grid}, j.state, j.result_path
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.key = cj.job_key
WHERE c.name = $1 AND ($2 IS NULL OR j.kind = $2)
  AND ($3 IS NULL OR j.seed = $3){grid_filter}
ORDER BY j.id
