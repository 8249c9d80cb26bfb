"""``python -m bladerepair``: the command line (:mod:`bladerepair.cli.main`)."""

import sys

from bladerepair.cli.main import main

sys.exit(main())
