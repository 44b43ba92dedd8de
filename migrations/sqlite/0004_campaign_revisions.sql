-- 0004: the revision history of every campaign name, and the jobs that left a campaign when a
-- revision replaced it. `campaigns.definition` and `campaigns.file` are the current revision's.

-- The current revision of each campaign.
ALTER TABLE campaigns ADD COLUMN revision INTEGER NOT NULL DEFAULT 1;

-- One row per accepted revision of a campaign (never updated).
CREATE TABLE campaign_revisions (
    campaign_id  INTEGER NOT NULL REFERENCES campaigns (id), -- the campaign
    revision     INTEGER NOT NULL,            -- 1, 2, … in order of acceptance
    definition   TEXT    NOT NULL,            -- the TOML text as submitted
    canonical    TEXT    NOT NULL,            -- its content as JSON with sorted keys ('' before 0004)
    hash         TEXT    NOT NULL,            -- hex SHA-256 of `canonical` ('' before 0004)
    file         TEXT    NOT NULL,            -- the path it was submitted from
    jobs         INTEGER NOT NULL,            -- jobs in its expansion
    change       TEXT    NOT NULL,            -- new | extension | replacement
    submitted_at INTEGER NOT NULL,            -- time of the submission (ms)
    submitted_by TEXT    NOT NULL,            -- user name ('' before 0004)
    host         TEXT    NOT NULL,            -- host name ('' before 0004)
    PRIMARY KEY (campaign_id, revision)
) WITHOUT ROWID;

-- Campaigns submitted before 0004: their last definition is revision 1.
INSERT INTO campaign_revisions (campaign_id, revision, definition, canonical, hash, file, jobs, change, submitted_at, submitted_by, host)
SELECT id, 1, definition, '', '', file, (SELECT count(*) FROM campaign_jobs WHERE campaign_id = campaigns.id), 'new', submitted_at, '', ''
FROM campaigns;

-- Jobs that left a campaign when a revision replaced it: no longer its jobs (campaign_jobs
-- lists the current revision's only), kept to count them in `status`; their files stay.
CREATE TABLE superseded_jobs (
    campaign_id INTEGER NOT NULL REFERENCES campaigns (id), -- the campaign
    job_key     TEXT    NOT NULL,                           -- the job that left
    revision    INTEGER NOT NULL,                           -- the revision that replaced it
    PRIMARY KEY (campaign_id, job_key)
) WITHOUT ROWID;
