"""``python -m vismanip``: the same as the ``vismanip`` command."""

import sys

from .cli import main

sys.exit(main())
