"""``python -m xp_engine.sim2sim``: see ``xp_engine/sim2sim/__init__.py``."""

import sys

from xp_engine.sim2sim import main

sys.exit(main())
