SELECT kind, state, coalesce(error_kind, '') AS error_kind, coalesce(error_message, '') AS message, count(*) AS count
FROM jobs
WHERE state IN ('failed', 'dead', 'blocked') AND {filter}
GROUP BY 1, 2, 3, 4
ORDER BY 5 DESC
LIMIT 20
