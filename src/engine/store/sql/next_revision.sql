UPDATE campaigns SET file = $2, definition = $3, submitted_at = $4, revision = revision + 1
WHERE id = $1
RETURNING revision
