SELECT CAST(coalesce(sum(threads), 0) AS BIGINT) AS threads FROM workers WHERE heartbeat_at > $1
