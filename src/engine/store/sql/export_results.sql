SELECT j.key, r.name, r.value
FROM results r
JOIN jobs j ON j.id = r.job_id
WHERE j.key IN ({wanted})
ORDER BY j.key, r.name
