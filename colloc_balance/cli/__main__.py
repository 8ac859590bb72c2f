"""``python -m colloc_balance.cli``: the ``colloc-balance`` command."""
import sys

from colloc_balance.cli import main

sys.exit(main())
