SELECT key, kind, state, parameters, wall_seconds, provenance, {grid} FROM jobs ORDER BY id
