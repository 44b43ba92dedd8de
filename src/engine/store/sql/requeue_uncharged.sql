UPDATE jobs SET lease_owner = NULL, lease_expires_at = NULL, state = 'pending', expired_from = lease_owner
WHERE state = 'running' AND id = $1
RETURNING id, key, state
