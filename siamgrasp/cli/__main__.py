"""`python -m siamgrasp.cli`: the `siamgrasp` command."""

import sys

from siamgrasp.cli import main

sys.exit(main())
