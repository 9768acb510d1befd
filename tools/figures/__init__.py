"""Figures written as PNG: the only part of walter that imports matplotlib."""
