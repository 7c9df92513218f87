"""The locked bus's material (`swarm secure init`): a CA, the world's certificate, the newcomer
and observer credentials, the robots' client configuration. swarm_contract/secure_dir.py says
what the folder holds; world_server/locked_bus.py is how the world uses it."""
