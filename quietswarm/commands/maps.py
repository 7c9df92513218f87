"""`swarm maps`: corridor maps no one tuned for (quietswarm/maps; docs/autonomous.md).

    swarm maps --list                                  the families
    swarm maps bend --seed 3 --mode autonomous --out bend-3.toml    one map as a scenario file
    swarm maps bend --seed 3 --draw bend-3.png         run the three modes in-process, draw them
    swarm maps sharp_bend --size 20 --out sb.toml      a group of 20 instead of 10
    swarm maps --study --seeds 20 --sizes 5,10,20,40   the whole table (also: make autonomous-study)
"""

from __future__ import annotations

from pathlib import Path

from swarm_contract.errors import BadInput


def add(sub) -> None:
    p = sub.add_parser("maps", help="generate corridor maps as scenarios, draw them, or run the study")
    p.add_argument("family", nargs="?", help="a map family (see --list)")
    p.add_argument("--list", action="store_true", help="print the families and modes")
    p.add_argument("--seed", type=int, default=0, help="the map's seed (default 0)")
    p.add_argument("--size", type=int, default=10, help="robots in the group, 2..64 (default 10)")
    p.add_argument("--sizes", default="10", help="group sizes for --study, comma-separated (default 10)")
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
        from quietswarm.maps.study import run_study, size_table, summarize_sizes
        try:
            sizes = [int(x) for x in args.sizes.split(",")]
        except ValueError:
            sizes = []
        if not sizes or any(not 2 <= n <= 64 for n in sizes):
            raise BadInput(f"--sizes must be a comma-separated list of sizes 2..64, got {args.sizes!r}")
        if args.cluster is None and args.local_workers is None:
            rows = run_study(FAMILIES, range(args.seeds), MODES, workers=args.workers, sizes=sizes)
        else:
            from quietswarm.cluster.executor import open_executor
            with open_executor(args.cluster, args.local_workers, "swarm maps --study") as executor:
                rows = run_study(FAMILIES, range(args.seeds), MODES, executor=executor, sizes=sizes)
        print(size_table(summarize_sizes(rows)))
        return 0
    if args.family not in FAMILIES:
        raise BadInput(f"family must be one of {', '.join(FAMILIES)}, got {args.family!r}")
    if args.mode not in MODES:
        raise BadInput(f"--mode must be one of {', '.join(MODES)}, got {args.mode!r}")
    if args.seed < 0:
        raise BadInput(f"--seed must be >= 0, got {args.seed}")
    if not 2 <= args.size <= 64:
        raise BadInput(f"--size must be from 2 to 64, got {args.size}")
    if args.out is None and args.draw is None:
        raise BadInput("say what to do: --out FILE.toml, --draw FILE.png, --study or --list")
    m = corridor_map(args.family, args.seed, args.size)
    if args.out is not None:
        from quietswarm.maps.toml_out import dumps
        size = "" if args.size == 10 else f" --size {args.size}"
        header = (f"Corridor map {args.family}, seed {args.seed}, {args.size} robots, switching {args.mode}: "
                  f"written by\n`swarm maps {args.family} --seed {args.seed}{size} --mode {args.mode}` "
                  f"(quietswarm/maps).")
        args.out.write_text(dumps(m.scenario_dict(args.mode), header))
        print(args.out)
    if args.draw is not None:
        from quietswarm.maps.figures import draw_modes
        print(draw_modes(m, args.draw))
    return 0
