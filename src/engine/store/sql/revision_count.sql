SELECT revision, (SELECT count(*) FROM campaign_revisions WHERE campaign_id = $1) AS revisions
FROM campaigns
WHERE id = $1
