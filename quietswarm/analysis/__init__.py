"""Reading runs: everything here reads records (never a live world) and draws or measures.

    run_data.py      a record as arrays (quietswarm.load_record)
    invariants.py    the one invariant checker (`swarm check`, the tests, campaigns)
    formation.py     line spread, V angle, time to form
    linkstats.py     how links end: by range or by occlusion
    plots.py         the paper's figures (`swarm plot`)
    timing_stats.py  where a period's time goes (`swarm timing`)
    timing_plots.py  ... and its figures
"""
