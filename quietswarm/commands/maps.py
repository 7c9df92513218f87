"""`swarm maps`: corridor maps no one tuned for (quietswarm/maps; docs/autonomous.md).

    swarm maps --list                                  the families
    swarm maps bend --seed 3 --mode autonomous --out bend-3.toml    one map as a scenario file
    swarm maps bend --seed 3 --draw bend-3.png         run the three modes in-process, draw them
    swarm maps --study --seeds 20                      the whole table (also: make autonomous-study)
"""

from __future__ import annotations

from pathlib import Path


def add(sub) -> None:
    p = sub.add_parser("maps", help="generate corridor maps as scenarios, draw them, or run the study")
    p.add_argument("family", nargs="?", help="a map family (see --list)")
    p.add_argument("--list", action="store_true", help="print the families and modes")
    p.add_argument("--seed", type=int, default=0, help="the map's seed (default 0)")
    p.add_argument("--mode", default="autonomous",
                   help="switching: autonomous, preloaded or none (default autonomous)")
    p.add_argument("--out", type=Path, metavar="FILE.toml", help="write the map as a scenario file")
    p.add_argument("--draw", type=Path, metavar="FILE.png",
                   help="run the three modes in-process and draw their paths side by side")
    p.add_argument("--study", action="store_true",
                   help="every family x --seeds x mode, in-process; print the table")
    p.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 for --study (default 20)")
    p.add_argument("--workers", type=int, default=1, help="processes for --study (default 1)")
    from quietswarm.cluster.executor import add_cluster_arguments
    add_cluster_arguments(p)       # --study on a Dask cluster: the same table, byte for byte
    p.set_defaults(run=cmd_maps)


def cmd_maps(args) -> int:
    from quietswarm.maps.generator import FAMILIES, MODES, corridor_map
    if args.list:
        print("families: " + ", ".join(FAMILIES))
        print("modes:    " + ", ".join(MODES))
        return 0
    if args.study:
        from quietswarm.maps.study import markdown_table, run_study, summarize
        if args.cluster is None and args.local_workers is None:
            rows = run_study(FAMILIES, range(args.seeds), MODES, workers=args.workers)
        else:
            from quietswarm.cluster.executor import open_executor
            with open_executor(args.cluster, args.local_workers, "swarm maps --study") as executor:
                rows = run_study(FAMILIES, range(args.seeds), MODES, executor=executor)
        print(markdown_table(summarize(rows)))
        return 0
    if args.family not in FAMILIES:
        print(f"swarm maps: family must be one of {', '.join(FAMILIES)}, got {args.family!r}")
        return 2
    if args.mode not in MODES:
        print(f"swarm maps: --mode must be one of {', '.join(MODES)}, got {args.mode!r}")
        return 2
    if args.seed < 0:
        print(f"swarm maps: --seed must be >= 0, got {args.seed}")
        return 2
    if args.out is None and args.draw is None:
        print("swarm maps: say what to do: --out FILE.toml, --draw FILE.png, --study or --list")
        return 2
    m = corridor_map(args.family, args.seed)
    if args.out is not None:
        from quietswarm.maps.toml_out import dumps
        header = (f"Corridor map {args.family}, seed {args.seed}, switching {args.mode}: written by\n"
                  f"`swarm maps {args.family} --seed {args.seed} --mode {args.mode}` (quietswarm/maps).")
        args.out.write_text(dumps(m.scenario_dict(args.mode), header))
        print(args.out)
    if args.draw is not None:
        from quietswarm.maps.figures import draw_modes
        print(draw_modes(m, args.draw))
    return 0
