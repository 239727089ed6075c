# error: expected a mapping
- 1
- 2
