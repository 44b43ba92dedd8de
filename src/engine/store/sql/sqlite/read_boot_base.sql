SELECT base_ms FROM lease_clock WHERE boot_id = $1
