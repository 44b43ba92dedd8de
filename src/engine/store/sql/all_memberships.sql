SELECT cj.job_key, c.name AS campaign FROM campaign_jobs cj JOIN campaigns c ON c.id = cj.campaign_id ORDER BY c.name
