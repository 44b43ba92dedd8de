UPDATE campaigns SET cancelled = 1 WHERE name = $1
