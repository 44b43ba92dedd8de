SELECT name FROM campaigns ORDER BY name
