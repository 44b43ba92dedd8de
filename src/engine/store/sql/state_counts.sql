SELECT kind, state, count(*), coalesce(sum(wall_seconds), 0.0)
FROM jobs
WHERE {filter}
GROUP BY kind, state
