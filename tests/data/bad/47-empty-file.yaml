# error: expected a mapping
