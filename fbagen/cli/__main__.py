"""``python -m fbagen.cli``: the ``fbagen`` command."""

import sys

from .app import main

sys.exit(main())
