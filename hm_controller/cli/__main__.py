"""``python -m hm_controller.cli``: the ``hmcacc`` command."""

import sys

from . import main

sys.exit(main())
