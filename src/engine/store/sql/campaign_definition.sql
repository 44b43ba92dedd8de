SELECT name, file, definition FROM campaigns WHERE name = $1
