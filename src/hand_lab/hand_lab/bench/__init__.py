"""Every stage's benchmark, one module each: ``python -m hand_lab.bench.<stage>`` prints a table, then one JSON line."""
