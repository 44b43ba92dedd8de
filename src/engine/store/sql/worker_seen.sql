SELECT heartbeat_at FROM workers WHERE id = $1
