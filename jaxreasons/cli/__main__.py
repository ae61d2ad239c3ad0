import sys

from jaxreasons.cli._main import main

sys.exit(main())
