"""``python -m avlib`` is the ``avlib`` command."""

from avlib.cli import main

raise SystemExit(main())
