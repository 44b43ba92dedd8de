SELECT key, state, kind FROM jobs WHERE key IN ({keys}) ORDER BY id{lock}
