"""The ``gimbalctl`` command line (the console script ``gimbalctl = "gimbalctl.cli:main"``).

Imports run one way: :mod:`~gimbalctl.cli.dispatch` (entry point, exit codes, signals) ->
:mod:`~gimbalctl.cli.commands` (one handler per subcommand) -> :mod:`~gimbalctl.cli.targets`
(flags -> waypoint) and :mod:`~gimbalctl.cli.plotting` (CSV and PNG of a plan) ->
:mod:`~gimbalctl.cli.parser` (the argparse tree, each flag by its own name). The CLI calls only
the public API (``gimbalctl``, its errors, clock and file formats); this package exports only
:func:`main` and must stay cheap to import (no numpy until a command runs).
"""

from gimbalctl.cli.dispatch import main

__all__ = ["main"]
