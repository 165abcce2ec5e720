"""``python -m snake_control.cli``: the ``snake-pin`` command."""

import sys

from . import main

__all__: list[str] = []

sys.exit(main())
