"""`python -m world_server SCENARIO ...` is `swarm world SCENARIO ...`."""

import sys

from quietswarm.cli import main

if __name__ == "__main__":
    sys.exit(main(["world", *sys.argv[1:]]))
