"""``python -m gimbalctl``: the command line (see :mod:`gimbalctl.cli`); imports only that."""

from gimbalctl.cli import main

raise SystemExit(main())
