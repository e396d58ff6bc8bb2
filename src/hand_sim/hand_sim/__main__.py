"""``python -m hand_sim`` runs the ``hand-sim`` CLI."""

import sys

from .cli import main

sys.exit(main())
