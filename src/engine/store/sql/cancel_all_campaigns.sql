UPDATE campaigns SET cancelled = 1
