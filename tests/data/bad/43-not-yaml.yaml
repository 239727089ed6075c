# error: not valid YAML
plant: [1, 2
