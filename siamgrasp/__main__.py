"""`python -m siamgrasp`: the same CLI as the `siamgrasp` command."""

import sys

from siamgrasp.cli import main

sys.exit(main())
