SELECT provenance FROM jobs WHERE key = $1
