"""Rerun recordings: the sink, its entity trees, the default blueprint, reading ``.rrd``
files back, screenshots. The only part of walter that imports ``rerun``."""
