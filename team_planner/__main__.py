import sys

from team_planner.cli import main

sys.exit(main())
