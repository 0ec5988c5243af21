"""siamgrasp.datasets: the only code that reads or writes LeRobot files.

- `RunStore`, `VersionInfo`: versioned, immutable artifacts of a run directory (store.py).
- Trials: `write_trials`, `read_trials`, `read_trial_table`, `read_top_images`,
  `read_side_images`, `with_scores` (trials.py); features in features.py.
- Pre-samples: `write_presamples`, `read_presamples` (presamples.py).
- `content_hash`: sha256 of a dataset's decoded values (hashing.py).
- `TrialJournal`: the crash-safe, fsync'd journal of completed trials (journal.py).
- `open_lerobot(path)`: a version as a `LeRobotDataset`, quietly (lerobot_writer.py).
Every user-facing failure is a one-line `DatasetError` naming the file.
"""

from siamgrasp.datasets.features import (
    DEFAULT_IMAGE_SHAPE,
    TRIAL_FEATURES,
    presample_features,
    stored_trial,
    trial_features,
    trials_equal,
)
from siamgrasp.datasets.hashing import content_hash, files_hash
from siamgrasp.datasets.journal import TrialJournal
from siamgrasp.datasets.lerobot_writer import open_lerobot
from siamgrasp.datasets.presamples import read_presamples, write_presamples
from siamgrasp.datasets.store import METRICS_FILE, RunStore, VersionInfo, input_ref, provenance_key
from siamgrasp.datasets.trials import (
    read_side_images,
    read_top_images,
    read_trial_table,
    read_trials,
    with_scores,
    write_trials,
)

__all__ = [
    "DEFAULT_IMAGE_SHAPE",
    "METRICS_FILE",
    "TRIAL_FEATURES",
    "RunStore",
    "TrialJournal",
    "VersionInfo",
    "content_hash",
    "files_hash",
    "input_ref",
    "open_lerobot",
    "presample_features",
    "provenance_key",
    "read_presamples",
    "read_side_images",
    "read_top_images",
    "read_trial_table",
    "read_trials",
    "stored_trial",
    "trial_features",
    "trials_equal",
    "with_scores",
    "write_presamples",
    "write_trials",
]
