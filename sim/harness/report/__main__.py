"""``python -m sim.harness.report DIR...`` — same as ``ducct-report``."""

import sys

from sim.harness.report.cli import main

sys.exit(main())
