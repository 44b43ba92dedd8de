SELECT name, file, definition
FROM campaigns
WHERE id IN (SELECT campaign_id FROM campaign_jobs WHERE job_key IN ({wanted}))
ORDER BY name
