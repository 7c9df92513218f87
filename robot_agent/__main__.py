"""`python -m robot_agent ...` is `swarm robot ...`: one robot process."""

import sys

from quietswarm.cli import main

if __name__ == "__main__":
    sys.exit(main(["robot", *sys.argv[1:]]))
