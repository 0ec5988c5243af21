"""Rerun recordings of trial histories, the paper's figures, and a run report.

- `write_recording(root, out, *, spawn=False, serve=False) -> Path` (recording.py): the
  `.rrd` of a run's trial history, made from its versions and metrics.jsonl.
- `log_run(rec, root)`, `live_stream()` (recording.py): the same history logged into any
  stream, e.g. a live viewer that `run --live` refreshes after every scene.
- `write_report(root, out_dir=None) -> Path` (report.py): Fig. 4-6 as PNGs and Table II,
  gathered in report.md (default R/report/report.md).
Both only read the run directory.
"""

from siamgrasp.viz.recording import live_stream, log_run, write_recording
from siamgrasp.viz.report import write_report

__all__ = ["live_stream", "log_run", "write_recording", "write_report"]
