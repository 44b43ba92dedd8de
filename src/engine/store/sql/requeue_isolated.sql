UPDATE jobs SET isolate = TRUE, lease_owner = NULL, lease_expires_at = NULL, state = 'pending'
WHERE state = 'running' AND id = $1
RETURNING id, key, state
