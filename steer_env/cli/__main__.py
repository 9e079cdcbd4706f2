import sys

from steer_env.cli import main

sys.exit(main())
