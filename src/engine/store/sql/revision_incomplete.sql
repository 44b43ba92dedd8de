SELECT c.revision
FROM campaigns c
JOIN campaign_revisions r ON r.campaign_id = c.id AND r.revision = c.revision
WHERE c.id = $1 AND r.completed_at IS NULL
