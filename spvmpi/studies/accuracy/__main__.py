import sys

from spvmpi.studies.accuracy.command import main

sys.exit(main())
