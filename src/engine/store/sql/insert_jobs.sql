INSERT INTO jobs (key, kind, seed, parameters, created_at, deps_left, state, error_kind, error_message,
  {grid})
{values}
