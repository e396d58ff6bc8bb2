"""Reference implementations that tests and benchmarks check the production cores against (slow, obviously right)."""
