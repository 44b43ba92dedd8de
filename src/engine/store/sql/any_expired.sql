SELECT id FROM jobs WHERE state = 'running' AND lease_expires_at < $1 LIMIT 1
