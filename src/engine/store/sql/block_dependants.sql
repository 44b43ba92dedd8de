WITH RECURSIVE down(key) AS (
  SELECT job_key FROM job_deps WHERE dep_key = $1
  UNION SELECT d.job_key FROM job_deps d JOIN down ON d.dep_key = down.key)
UPDATE jobs SET state = 'blocked', error_kind = 'blocked', error_message = $2
WHERE key IN (SELECT key FROM down) AND state = 'pending'
