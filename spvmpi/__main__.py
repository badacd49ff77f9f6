"""``python -m spvmpi ...`` is the ``spvmpi`` console script."""
import sys

from spvmpi.cli import main

sys.exit(main())
