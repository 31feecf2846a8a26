"""``python -m bilatune``: the ``bilatune`` command line."""

from .app.cli import main

raise SystemExit(main())
