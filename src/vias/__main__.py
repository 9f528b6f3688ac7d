import sys

from vias.cli import main

sys.exit(main())
