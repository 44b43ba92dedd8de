INSERT INTO jobs (key, kind, seed, dphi, gamma, omega, parameters, created_at, deps_left, state,
  error_kind, error_message)
{values}
