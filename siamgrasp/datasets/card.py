"""A Hub dataset card (README.md) for every published dataset version, made with LeRobot's
own card template: what the version is, which stage made it from which inputs, and its
content hash, so a version pushed to the Hub explains itself."""

import json
from pathlib import Path
from typing import Any

from siamgrasp.datasets.revisions import LATEST, revision_name

ROBOT_TYPE = "siamgrasp_mujoco_cell"  # info.json's robot_type: the simulated cell (sim/)
# LeRobotDataset picks a video decoder whenever it opens or creates a dataset, videos or not:
# left to choose, it imports torchcodec, which logs a ~100-line traceback where FFmpeg's
# libraries are missing. Our datasets hold no video, so naming PyAV skips that probe, and
# nothing is ever decoded with it.
VIDEO_BACKEND = "pyav"
CARD_FILE = "README.md"
PAPER = "Suzuki et al., online self-supervised learning with SSD and Siamese networks"
# The licence the datasets are published under: the card's `license` field (a Hub licence
# identifier, as LeRobot's card template asks) and its License line. CC BY 4.0, as the YCB
# object scans some scenes render (siamgrasp/sim/assets/ycb/NOTICE.txt), which ask for the
# same attribution.
DATASET_LICENSE = "cc-by-4.0"


def write_card(path: Path, record: dict[str, Any]) -> None:
    """README.md at `path` (a staged dataset version) from its provenance `record`."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    inputs = ", ".join(f"{i['name']}@v{i['version']}" for i in record["inputs"]) or "none"
    info = json.loads((path / "meta" / "info.json").read_text())
    seed = "no random draws" if record["seed"] is None else f"seed {record['seed']}"
    example = revision_name(record["name"], 1)
    pattern = example.removesuffix("0001") + "NNNN"
    description = (
        f"`{record['name']}`: made by the siamgrasp `{record['stage']}` stage "
        f"(package {record['package_version']}, {seed}) from {inputs}. "
        f"Content hash (over the decoded values) `{record['content_hash']}`; the full "
        "provenance (config, inputs with their hashes) is in provenance.json beside this card."
        f"\n\nOn the Hub each version is the tag `{pattern}` and `{LATEST}` "
        f'the latest: `LeRobotDataset(repo_id, revision="{example}", '
        f'video_backend="{VIDEO_BACKEND}")`. '
        "It holds no video: naming a video backend keeps LeRobot from probing torchcodec."
    )
    structure = f"[meta/info.json](meta/info.json):\n```json\n{json.dumps(info, indent=2)}\n```\n"
    card = create_lerobot_dataset_card(
        tags=["siamgrasp", "grasping", "simulation", record["name"]],
        dataset_description=description,
        dataset_structure=structure,
        paper=PAPER,
        license=DATASET_LICENSE,
    )
    target = path / CARD_FILE
    # A version built from a base hard-links the base's unchanged files, its card among
    # them: a new file, never a write through the link into the published base.
    target.unlink(missing_ok=True)
    target.write_text(str(card))
