SELECT id FROM workers WHERE heartbeat_at < $1 ORDER BY id
