"""The main job. For now: the in-process paper reproduction (see paper_repro)."""
from __future__ import annotations

import sys

from cg_bringup.paper_repro import main

if __name__ == '__main__':
    sys.exit(main())
