UPDATE campaign_revisions SET completed_at = $3
WHERE campaign_id = $1 AND revision = $2 AND completed_at IS NULL
