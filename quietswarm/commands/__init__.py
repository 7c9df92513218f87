"""The `swarm` subcommands, one module per family; each module's ``add(subparsers)`` declares
its commands and sets ``run`` on their arguments (a function of the parsed arguments that
returns the exit status). quietswarm/cli.py builds the parser from ``FAMILIES`` and runs it.

A new subcommand is a new module here and one line in ``FAMILIES``.
"""

FAMILIES = ("run", "robot", "router", "check", "plot", "timing", "faults", "secure", "replay",
            "view", "export", "maps", "ros2")
