import sys

from quarc.cli import main

sys.exit(main())
