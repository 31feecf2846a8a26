"""``python -m bilatune.app``: the ``bilatune`` command line (as ``python -m bilatune``)."""

from .cli import main

raise SystemExit(main())
