"""``python -m skvprseq.cli``: the ``skvprseq`` command."""

import sys

from . import main

sys.exit(main())
