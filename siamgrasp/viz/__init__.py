"""Rerun recordings of trial histories, the paper's figures, and a run report.

- `write_recording(root, out, *, spawn=False, serve=False) -> Path` (recording.py): the
  `.rrd` of a run's trial history, made from its versions and metrics.jsonl.
- `write_report(root, out_dir=None) -> Path` (report.py): Fig. 4-6 as PNGs and Table II,
  gathered in report.md (default R/report/report.md).
Both only read the run directory.
"""

from siamgrasp.viz.recording import write_recording
from siamgrasp.viz.report import write_report

__all__ = ["write_recording", "write_report"]
