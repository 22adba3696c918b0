import sys

from pointshape.cli import main

sys.exit(main())
