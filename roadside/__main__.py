import sys

from roadside.cli import main

sys.exit(main())
