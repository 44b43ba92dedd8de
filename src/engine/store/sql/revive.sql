UPDATE jobs SET state = 'pending', error_kind = NULL, error_message = NULL
WHERE state = 'cancelled' AND key IN ({keys})
