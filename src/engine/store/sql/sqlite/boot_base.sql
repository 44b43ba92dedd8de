INSERT INTO lease_clock (boot_id, base_ms) VALUES ($1, $2) ON CONFLICT (boot_id) DO NOTHING
