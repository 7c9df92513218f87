"""Many independent runs, here one after another or on a Dask cluster, one run per worker.

    with open_executor(address=None, local_workers=None) as ex:     # Sequential(): as before
        for done in ex.run(fn, jobs):                               # Done: index, value, host, lost_on
            ...

`fn` is a module-level function (a Dask worker imports it by name) that starts any process it
needs as a fresh child (never a fork of the worker). Every run asks for the worker resource
``swarm=1``: workers started as ``dask worker ADDR --resources swarm=1 --nthreads 1`` hold one run
each. Before the first run the caller refuses a scheduler it cannot reach, one with no worker
holding the resource, and a worker with another quietswarm (facts.quietswarm_version). A run
lost with its worker is run again by Dask; the caller sees where (Done.lost_on). docs/cluster.md.
"""
