INSERT INTO results (job_id, name, value)
{values}
ON CONFLICT DO NOTHING
