SELECT count(*) AS workers FROM workers
