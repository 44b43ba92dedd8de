UPDATE jobs SET deps_left = deps_left - 1 WHERE key IN (SELECT job_key FROM job_deps WHERE dep_key = $1)
