import sys

from orni_aero.cli import main

sys.exit(main())
