"""``python -m twitchfit``: the same as the ``twitchfit`` command."""
import sys

from .cli.main import main

sys.exit(main())
