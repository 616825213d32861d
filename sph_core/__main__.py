import sys

from sph_core.cli import main

sys.exit(main())
