UPDATE jobs SET lease_expires_at = $3
WHERE id = $1 AND lease_owner = $2 AND lease_epoch = $4 AND state = 'running'
