"""Investigations: scripts that measured one question about the cell or the method, whose
answers the docs record (each script's first line says what it measures; its record is in
benchmarks/results/). They run as the benchmarks do: `python -m benchmarks.investigations.NAME`.
"""
