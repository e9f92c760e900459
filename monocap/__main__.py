"""``python -m monocap ...`` runs the ``monocap`` command."""
import sys

from .cli import main

sys.exit(main())
