SELECT CAST(coalesce(sum(threads), 0) AS BIGINT) FROM workers WHERE heartbeat_at > $1
