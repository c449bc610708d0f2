"""``python -m tcpest_cli`` is the same as the ``tcpest`` command."""
import sys

from tcpest_cli.main import main

sys.exit(main())
