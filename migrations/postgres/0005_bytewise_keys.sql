-- 0005 (PostgreSQL): job keys compared byte by byte, and memberships without a row-by-row
-- foreign-key check, so that a submission of 10⁵ jobs is not dominated by either.
--
-- Keys are lowercase hex: the "C" collation orders them as SQLite's BINARY does and compares
-- them with memcmp rather than the locale's rules. Every column that holds a job key gets it,
-- so joins between them compare under one collation.
ALTER TABLE jobs ALTER COLUMN key TYPE TEXT COLLATE "C";
ALTER TABLE job_deps ALTER COLUMN job_key TYPE TEXT COLLATE "C", ALTER COLUMN dep_key TYPE TEXT COLLATE "C";
ALTER TABLE campaign_jobs ALTER COLUMN job_key TYPE TEXT COLLATE "C";
ALTER TABLE superseded_jobs ALTER COLUMN job_key TYPE TEXT COLLATE "C";

-- A campaign row is never deleted, and a membership is written only by the submission that
-- read its campaign's id under the graph lock in the same transaction, so the reference
-- could not fail; checking it costs a look-up of the campaign per membership row (a third of
-- the memberships' insert time at 10⁵ jobs). SQLite keeps the constraint.
ALTER TABLE campaign_jobs DROP CONSTRAINT campaign_jobs_campaign_id_fkey;
