"""``python -m snake_pin.cli``: the ``snake-pin`` command."""

import sys

from . import main

__all__: list[str] = []

sys.exit(main())
