"""``python -m conformap`` runs the command line."""

import sys

from conformap.cli import entry

sys.exit(entry())
