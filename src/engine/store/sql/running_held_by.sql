SELECT count(*) AS jobs FROM jobs WHERE state = 'running' AND lease_owner = $1
