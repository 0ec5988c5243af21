"""Stages: reproducible transforms from named inputs (versions, config, seed) to a new version.

`pipeline/` wires the world (`sim/`), the models (`models/`) and the datasets (`datasets/`).
"""
