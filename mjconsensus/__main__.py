import sys

from mjconsensus.cli import main

sys.exit(main())
