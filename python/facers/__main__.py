"""``python -m facers``: the command line."""

from facers.cli import run

run()
