SELECT id, lease_owner FROM jobs WHERE state = 'running' AND lease_expires_at < $1 ORDER BY id
