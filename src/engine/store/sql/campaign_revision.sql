SELECT revision FROM campaigns WHERE id = $1
