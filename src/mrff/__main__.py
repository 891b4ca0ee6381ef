"""``python -m mrff`` runs the ``mrff`` command."""

import sys

from mrff.cli import main

sys.exit(main())
