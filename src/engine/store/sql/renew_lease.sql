UPDATE jobs SET lease_expires_at = $3, state = 'running', lease_owner = $2, expired_from = NULL
WHERE id = $1 AND lease_epoch = $4
  AND ((lease_owner = $2 AND state = 'running')
       OR (state = 'pending' AND lease_owner IS NULL AND expired_from = $2))
