UPDATE jobs SET state = 'running', lease_owner = $1, lease_expires_at = $2, attempts = attempts + 1,
  lease_epoch = lease_epoch + 1, started_at = $3
WHERE id IN (SELECT id FROM jobs WHERE state = 'pending' AND deps_left = 0 AND kind IN ({kinds})
               AND (retry_after IS NULL OR retry_after <= $3) AND (NOT isolate OR $5){scope}
             ORDER BY id LIMIT $4 FOR UPDATE SKIP LOCKED)
RETURNING id, key, kind, seed, {grid}, parameters, attempts, lease_epoch AS epoch, isolate
