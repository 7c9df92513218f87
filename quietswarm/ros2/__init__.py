"""The swarm as ROS 2 sees it, with no ROS 2 installed (docs/seeing.md, "In RViz2 over rmw_zenoh").

    graph.py       rmw_zenoh's layout: data keys, liveliness tokens, QoS strings, attachments
    type_hash.py   RIHS01 type hashes from the standard message definitions
    messages.py    the public state as CDR messages: PoseArray, MarkerArray, TFMessage, Clock
    publisher.py   `swarm ros2`: the world's public state republished on rmw_zenoh's keys
    bag.py         `swarm export --format ros2bag`: a record as a ROS 2 bag (MCAP storage)
    quietswarm.rviz  an RViz2 configuration for the topics
"""
