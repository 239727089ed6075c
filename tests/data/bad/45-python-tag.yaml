# error: not valid YAML
plant: !!python/object/apply:os.system ['echo hi']
