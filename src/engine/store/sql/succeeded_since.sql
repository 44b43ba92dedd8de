SELECT count(*) AS jobs FROM jobs WHERE state = 'succeeded' AND finished_at > $2 AND {filter}
