import sys

from flightstack.cli import main

sys.exit(main())
