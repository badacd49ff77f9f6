"""``python -m spvmpi ...`` is the ``spvmpi`` console script."""
import sys

from .cli import main

sys.exit(main())
