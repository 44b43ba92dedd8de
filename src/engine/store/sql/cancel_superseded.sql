UPDATE jobs SET state = 'cancelled', error_kind = 'cancelled', error_message = 'left its campaign (revision replaced)',
  lease_owner = NULL, lease_expires_at = NULL
WHERE state IN ('pending', 'running', 'blocked')
  AND NOT EXISTS (SELECT 1 FROM campaign_jobs cj JOIN campaigns c ON c.id = cj.campaign_id
                  WHERE cj.job_key = jobs.key AND c.cancelled = 0) AND key IN ({keys})
