UPDATE jobs SET state = 'pending', lease_owner = NULL, lease_expires_at = NULL,
  wall_seconds = wall_seconds + $3
WHERE id = $1 AND lease_owner = $2 AND lease_epoch = $4 AND state = 'running'
