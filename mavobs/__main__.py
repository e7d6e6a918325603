import sys

from mavobs.cli import main

sys.exit(main())
