"""``python -m r3lib``: see :mod:`r3lib.cli`."""
from .cli import main

raise SystemExit(main())
