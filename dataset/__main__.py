"""``python -m dataset generate --count N --out DIR ...`` (see :mod:`dataset.generate`)."""

import sys

from .generate import main

if __name__ == "__main__":
    sys.exit(main())
