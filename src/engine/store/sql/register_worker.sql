INSERT INTO workers (id, host, pid, process_start, threads, started_at, heartbeat_at, boot_id, pid_namespace)
VALUES ($1, $2, $3, $4, $5, $6, $6, $7, $8)
ON CONFLICT (id) DO UPDATE SET host = excluded.host, pid = excluded.pid,
  process_start = excluded.process_start, threads = excluded.threads, started_at = excluded.started_at,
  heartbeat_at = excluded.heartbeat_at, boot_id = excluded.boot_id, pid_namespace = excluded.pid_namespace
