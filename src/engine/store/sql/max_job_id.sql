SELECT CAST(coalesce(max(id), 0) AS BIGINT) FROM jobs
