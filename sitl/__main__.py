from sitl.cli import main
import sys
sys.exit(main())
