"""``python -m hmi``: the ``hmi`` command."""

from hmi.cli import main

raise SystemExit(main())
