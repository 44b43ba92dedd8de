SELECT r.job_id, r.name, r.value
FROM results r
WHERE r.job_id IN (
  SELECT j.id
  FROM campaign_jobs cj
  JOIN campaigns c ON c.id = cj.campaign_id
  JOIN jobs j ON j.key = cj.job_key
  WHERE c.name = $1 AND ($2 IS NULL OR j.kind = $2)
    AND ($3 IS NULL OR j.seed = $3){grid_filter})
