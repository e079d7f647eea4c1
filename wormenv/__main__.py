"""``python -m wormenv ...``: the same command line as the ``wormenv`` script."""
import sys

from wormenv.cli import main

sys.exit(main())
