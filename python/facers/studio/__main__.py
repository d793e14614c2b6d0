"""``python -m facers.studio``: the studio's command line."""

from . import main

raise SystemExit(main())
