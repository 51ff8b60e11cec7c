"""``python -m fdi_repro``: the ``fdi-repro`` command without the console script."""

import sys

from .cli import main

sys.exit(main())
