"""``python tools/parameter_docs.py [--check]``: docs/topics-and-parameters.md's tables.

They come from the nodes' declarations; the generator is ``testkit/parameter_tables.py``, which
the document's test imports too (``source env.sh`` first).
"""

from __future__ import annotations

import sys

from parameter_tables import main

if __name__ == "__main__":
    sys.exit(main())
