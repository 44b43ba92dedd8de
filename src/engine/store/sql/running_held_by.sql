SELECT count(*) FROM jobs WHERE state = 'running' AND lease_owner = $1
