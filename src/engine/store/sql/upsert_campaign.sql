INSERT INTO campaigns (name, file, definition, cancelled, submitted_at, revision) VALUES ($1, $2, $3, 0, $4, 1)
ON CONFLICT (name) DO UPDATE SET cancelled = 0
RETURNING id, revision, definition
