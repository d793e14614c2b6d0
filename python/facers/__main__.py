"""``python -m facers``: the command line."""

from facers.cli import main

raise SystemExit(main())
