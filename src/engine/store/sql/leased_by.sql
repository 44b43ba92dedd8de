SELECT id FROM jobs WHERE state = 'running' AND lease_owner = $1 ORDER BY id
