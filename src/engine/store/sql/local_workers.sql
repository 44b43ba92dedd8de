SELECT id, host, pid, process_start, threads, boot_id, pid_namespace FROM workers WHERE host = $1
