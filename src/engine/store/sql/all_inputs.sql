SELECT job_key, dep_key AS input_key FROM job_deps ORDER BY job_key, dep_key
