"""One module per task; every module here is imported by the registry (a new task is one new file)."""
