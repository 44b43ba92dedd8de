SELECT key, kind, seed, {grid}, parameters, state, attempts, wall_seconds, result_path,
  provenance
FROM jobs
WHERE key IN ({wanted})
ORDER BY id
