"""``python -m robustwf.link serve ...``: the link's command line on its own."""

import sys

from robustwf.link.cli import main

sys.exit(main())
