"""``python -m insthermal`` is the ``insthermal`` command."""

import sys

from insthermal.cli import main

sys.exit(main())
