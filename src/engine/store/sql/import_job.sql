INSERT INTO jobs (key, kind, seed, dphi, gamma, omega, parameters, state, attempts, wall_seconds,
  result_path, provenance, created_at, finished_at, deps_left)
VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15)
ON CONFLICT (key) DO NOTHING
RETURNING id
