import sys

from central.process import main

sys.exit(main())
