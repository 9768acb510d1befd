"""Benchmarks (``walter bench NAME``): speed as ratios to a same-run baseline, and the
synthetic recording used by tests and the sink benchmark."""
