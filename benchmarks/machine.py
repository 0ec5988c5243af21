"""What every benchmark record says about the machine it was measured on."""

import os
import platform


def machine_record() -> dict:
    """Platform, CPU count and the load when the measurement started (shared cores: the
    load says how far absolute times can be trusted; `load_average_at_end` is added last)."""
    return {
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
    }
