SELECT count(*) FROM jobs WHERE state = 'succeeded' AND finished_at > $2 AND {filter}
