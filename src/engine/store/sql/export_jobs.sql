SELECT key, kind, seed, dphi, gamma, omega, parameters, state, attempts, wall_seconds, result_path,
  provenance
FROM jobs
WHERE key IN ({wanted})
ORDER BY id
