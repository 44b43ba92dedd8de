SELECT j.id, j.kind, j.seed, j.dphi, j.gamma, j.omega, j.state, j.result_path
FROM campaign_jobs cj
JOIN campaigns c ON c.id = cj.campaign_id
JOIN jobs j ON j.key = cj.job_key
WHERE c.name = $1 AND ($2 IS NULL OR j.kind = $2)
  AND ($3 IS NULL OR abs(j.dphi - $3) <= 1e-9 * abs($3))
  AND ($4 IS NULL OR abs(j.gamma - $4) <= 1e-9 * abs($4))
  AND ($5 IS NULL OR abs(j.omega - $5) <= 1e-9 * abs($5))
  AND ($6 IS NULL OR j.seed = $6)
ORDER BY j.id
