INSERT INTO campaign_revisions (campaign_id, revision, definition, canonical, hash, file, jobs, change, submitted_at,
  submitted_by, host)
VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)
ON CONFLICT DO NOTHING
