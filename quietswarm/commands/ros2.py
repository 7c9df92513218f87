"""`swarm ros2 --connect ENDPOINT`: the running swarm as ROS 2 topics, in rmw_zenoh's layout.

It reads the world's public state only, as `swarm view` does (--secure DIR: the observer
credential), and publishes /swarm/poses, /swarm/markers, /tf and /clock with the graph's
liveliness tokens, on the same bus or (--ros-listen / --ros-connect) on a bus of its own."""

from __future__ import annotations

from pathlib import Path

from quietswarm.commands.view import observer_zargs
from swarm_contract.errors import BadInput
from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_runtime.zenoh_session import ZenohArgs, add_zenoh_args

DISTROS = ("jazzy", "kilted", "lyrical")       # rmw_zenoh's, whose types carry RIHS01 hashes


def add(sub) -> None:
    p = sub.add_parser("ros2", help="publish a running world as ROS 2 topics (rmw_zenoh's layout; "
                                    "RViz2 and `ros2 topic` see it)")
    add_zenoh_args(p, default_mode="client")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of the run")
    p.add_argument("--secure", metavar="DIR", type=Path,
                   help="the locked bus: read the state with DIR/observer.json5 (needs --ros-listen or "
                        "--ros-connect: the observer credential may not put)")
    ros = p.add_argument_group("ROS 2 side")
    ros.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    ros.add_argument("--node", default="quietswarm", help="the node's name (default quietswarm)")
    ros.add_argument("--namespace", default="/", help="the node's namespace (default /)")
    ros.add_argument("--distro", choices=DISTROS, default="jazzy",
                     help="whose message definitions (and so type hashes) to use (default jazzy)")
    where = ros.add_mutually_exclusive_group()
    where.add_argument("--ros-listen", metavar="ENDPOINT",
                       help="publish on a router of our own listening here (ROS 2 nodes connect to it), "
                            "e.g. tcp/0.0.0.0:7448")
    where.add_argument("--ros-connect", metavar="ENDPOINT",
                       help="publish through this router instead (an rmw_zenohd, e.g. tcp/127.0.0.1:7447)")
    p.add_argument("--rviz-config", action="store_true",
                   help="print the path of the shipped RViz2 configuration (rviz2 -d \"$(swarm ros2 --rviz-config)\") "
                        "and exit")
    p.set_defaults(run=cmd_ros2)


def rviz_config() -> Path:
    import quietswarm.ros2
    return Path(quietswarm.ros2.__file__).with_name("quietswarm.rviz")


def cmd_ros2(args) -> int:
    from quietswarm.ros2.graph import Ros2NameError, check_domain, check_name
    from quietswarm.ros2.publisher import RosSide, serve
    from quietswarm.web.live import say_stderr
    if args.rviz_config:
        print(rviz_config())
        return 0
    zargs = observer_zargs(args)
    check_domain(args.domain)
    check_name(args.namespace, "--namespace")
    check_name("/" + args.node, "--node")
    if "/" in args.node:
        raise Ros2NameError(f"--node {args.node!r}: a node's name has no '/' (use --namespace)")
    ros_zargs = None
    if args.ros_listen:
        ros_zargs = ZenohArgs("router", listen=(args.ros_listen,))
    elif args.ros_connect:
        ros_zargs = ZenohArgs("client", connect=(args.ros_connect,))
    elif args.secure is not None:
        raise BadInput("--secure needs --ros-listen or --ros-connect: the observer credential reads "
                         "the state and may put nothing, so the ROS 2 topics go on a bus of their own")
    side = RosSide(args.domain, args.node, args.namespace, args.distro)
    return serve(zargs, Keys(args.prefix), side, ros_zargs, say=say_stderr)
