"""Process plumbing the robot and the world share: Zenoh sessions and threads, dying with the
parent, counting what is dropped. Below the two processes, beside the contract (it may import the
contract, never the other way round)."""
