SELECT j.key, e.event, e.worker, e.at
FROM job_events e
JOIN jobs j ON j.id = e.job_id
ORDER BY e.id
