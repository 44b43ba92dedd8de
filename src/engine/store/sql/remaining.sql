SELECT count(*) AS jobs FROM jobs WHERE state IN ('pending', 'running') AND kind IN ({kinds}){scope}
