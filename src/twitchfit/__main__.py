"""``python -m twitchfit``: the same as the ``twitchfit`` command."""
import sys

from .cli import main

sys.exit(main())
