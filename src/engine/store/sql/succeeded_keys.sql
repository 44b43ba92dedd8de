SELECT key FROM jobs WHERE state = 'succeeded'
