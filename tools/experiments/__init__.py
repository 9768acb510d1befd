"""Experiment library: train, the one walkway episode loop, checkpoints, compare,
eval-gaze, eval-vision and the grid-world runner. Importable and silent: results are
returned and written to files; nothing here parses arguments or prints."""
