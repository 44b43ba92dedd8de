SELECT kind || ' ' || substr(key, 1, 12) || ': ' || coalesce(error_message, state) AS message
FROM jobs
WHERE state IN ('failed', 'dead', 'blocked'){scope}
ORDER BY CASE WHEN state = 'blocked' THEN 1 ELSE 0 END, id
LIMIT 1
