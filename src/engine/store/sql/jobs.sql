SELECT key, kind, state, attempts, result_path
FROM jobs
ORDER BY id
