SELECT key, kind, state, parameters, wall_seconds, provenance, dphi FROM jobs ORDER BY id
