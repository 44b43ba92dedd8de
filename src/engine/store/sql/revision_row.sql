SELECT c.id, c.revision, c.definition, CAST(c.cancelled AS BIGINT) AS cancelled,
  CAST(CASE WHEN r.campaign_id IS NOT NULL AND r.completed_at IS NULL THEN 1 ELSE 0 END AS BIGINT) AS incomplete,
  COALESCE(r.change, 'new') AS change
FROM campaigns c
LEFT JOIN campaign_revisions r ON r.campaign_id = c.id AND r.revision = c.revision
WHERE c.name = $1
