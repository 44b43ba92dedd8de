SELECT CAST(coalesce(max(id), 0) AS BIGINT) AS max_id FROM jobs
