"""``python -m gimbalctl``: the command line (see :mod:`gimbalctl.cli`)."""

from gimbalctl.cli import main

raise SystemExit(main())
