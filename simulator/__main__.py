"""``python -m simulator``: see :func:`simulator.main`."""

from simulator import main

if __name__ == "__main__":
    raise SystemExit(main())
