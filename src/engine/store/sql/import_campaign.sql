INSERT INTO campaigns (name, file, definition, cancelled, submitted_at) VALUES ($1, $2, $3, 0, $4)
ON CONFLICT (name) DO NOTHING
