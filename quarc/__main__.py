import sys

from quarc.apps.cli import main

sys.exit(main())
