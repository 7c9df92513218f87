"""A Dask worker preload (tests/test_cluster.py): this worker says it runs another quietswarm."""

import quietswarm.cluster.facts as facts

facts.quietswarm_version = lambda: "0.0.9+elsewhere"
