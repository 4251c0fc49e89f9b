"""``python -m optform.cli``: the ``optform`` console script."""

import sys

from . import main

sys.exit(main())
