INSERT INTO jobs (key, kind, seed, parameters, state, attempts, wall_seconds, result_path, provenance,
  created_at, finished_at, deps_left, {grid})
VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, {grid_values})
ON CONFLICT (key) DO NOTHING
RETURNING id
