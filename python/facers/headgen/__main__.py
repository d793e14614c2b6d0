"""``python -m facers.headgen``: rewrite the packaged generic head (``facers/data``)."""

from . import main

if __name__ == "__main__":
    main()
