SELECT id, revision, definition FROM campaigns WHERE name = $1
