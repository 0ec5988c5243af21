"""The presets' names and what each is for, without their values (pipeline/run_config.py):
the command line lists and checks them without importing MuJoCo."""

PRESET_HELP = {
    "paper": "Algorithm 1's parameters",
    "medium": "the smallest loop that measures the method, ~10 minutes",
    "quick": "a few minutes on 2 cores",
    "tiny": "a smoke test",
}
PRESET_NAMES = tuple(PRESET_HELP)
DEFAULT_PRESET = "quick"  # what `run` and `compare` start from when no preset is named
