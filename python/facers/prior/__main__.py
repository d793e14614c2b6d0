"""``python -m facers.prior build``: regenerate the packaged shape prior (:mod:`.build`)."""

import sys

from .build import main

sys.exit(main())
