"""``python -m peginsert.cli``: the ``peginsert`` command."""

import sys

from peginsert.cli import main

sys.exit(main())
