"""`python -m robot_agent ...` is `swarm robot ...`: one robot process.

It does not go through the `swarm` CLI: a robot process imports only the wire contract, Zenoh
and its steering (no numpy, no scenario loader), so hundreds of them fit on one machine.
"""

import sys

from robot_agent.cli import exit_process, main

if __name__ == "__main__":
    exit_process(main(sys.argv[1:]))
