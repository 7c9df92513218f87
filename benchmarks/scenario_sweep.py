#!/usr/bin/env python3
"""Sweep a scenario over seeds with the in-process reference loop; one table row per seed.

    .venv/bin/python benchmarks/scenario_sweep.py scenarios/paper_corridor.toml --seeds 0-19
    .venv/bin/python benchmarks/scenario_sweep.py scenarios/paper_corridor.toml --seeds 0-19 --drop 0.05
    .venv/bin/python benchmarks/scenario_sweep.py scenarios/paper_v.toml --seeds 0-9

The loop is ``quietswarm.simulation.simulate`` written out (WorldCore for ground truth, one Controller
per slot, the same wire encoding), so with ``--drop 0`` it reproduces simulate() bit for bit
(``--self-check`` asserts that). ``--drop F`` emulates the asynchronous run, where some
commands miss their period: each period each robot independently, with probability F, does not
move (the world applies nothing for it, as it does for a missing or stale command). With
``--drop-mode command`` (default) the robot did compute its step (its switch plan / waypoint
index advanced) but the command was lost; with ``--drop-mode scan`` the robot never saw the scan
(its controller does not run that period). The drop stream is its own generator (seed, 7), so drops
never shift the world's sensing noise stream.

Columns (per seed):
  reached    leader_reached_step: the first step WorldCore.leader_at_end() holds (the leader
             near its last waypoint, see end_err), '-' if never
  done       first step after which the leader's own controller considers its path complete (its
             noisy fix within tolerance of the last waypoint); it then stays put
  end_err    true distance from the leader to its last waypoint at the end of the run.
             The leader stops once its noisy fix is within tolerance, i.e. up to
             tolerance + fix_error from the goal in truth. "reached" is whatever
             WorldCore.leader_at_end says (it used to test the bare tolerance, so a leader
             that did arrive could fail it; it now tests tolerance + fix_error). With
             --arrival fix a stop within tolerance + fix_error also counts (marked '*'),
             whichever version of leader_at_end is installed.
  margin     1 - reached / steps: the fraction of the run left after the leader arrived
  links_min  fewest mutual links over the run (Fig. 4; >= n - 1 is needed to be connected)
  conn       connected at every step (world_server.connectivity.is_connected)
  stuck      robots that were held by a wall for >= STUCK_PERIODS consecutive periods while
             their cost asked them to move (a disk stopped at wall contact does not slide)
  stuck_max  the longest such run, periods
  wall_min   smallest gap between a disk's rim and a wall over the run (centre distance - D/2)
  disk_hits  periods x robots in which another disk shortened a step (contact stops)
  lead_stall periods before arrival in which the leader moved < half its step_length
  lead_run   the longest run of such periods
  v_angle    (scenarios with exactly two follower groups whose last cost is a line) the V angle
             of the final formation, see v_angle_deg; v_moving: the same at the step the leader
             arrived (still moving: arms swept back by the trailing lag); vertex_ok: the leader
             is the robot farthest along the travel direction; arm_resid: the largest distance of
             a robot from its arm's fitted line.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from robot_agent.controller import Controller  # noqa: E402
from swarm_contract.scenario import Scenario, load_scenario  # noqa: E402
from swarm_contract.wire import (Command, Scan, decode_command, decode_scan, encode_command,  # noqa: E402
                                 encode_scan)
from world_server.ground_truth import WorldCore  # noqa: E402
from world_server.connectivity import is_connected  # noqa: E402
from world_server.motion import wall_clearance  # noqa: E402

STUCK_PERIODS = 25          # 1 s at dt_s = 0.04
STUCK_FRACTION = 0.2        # "held": moved less than this fraction of the (capped) command
STUCK_MIN_COMMAND = 1e-3    # ignore robots that are content to stay where they are


# ----------------------------------------------------------------------------- V angle


def principal_axis(points: np.ndarray) -> np.ndarray:
    """Unit direction of the best-fit line (total least squares) through (m, 2) points."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        raise ValueError("principal_axis: needs at least two points")
    centred = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return vt[0]


def v_angle_deg(positions_of_arm_a, positions_of_arm_b, vertex) -> float:
    """Opening angle, degrees in [0, 180], of a V with arms a and b meeting at ``vertex``.

    Each arm's direction is the principal axis of its positions (an arm of one robot uses the
    segment vertex -> robot instead), oriented to point from the vertex toward the arm's
    centroid; the angle is the one between the two oriented directions. The vertex (the leader)
    is used only to orient the axes, not in the fits, so an arm that is straight but does not
    quite meet the vertex still measures as straight. (quietswarm/analysis/formation.py has a variant
    that includes the vertex in each fit; on the shipped V runs the two agree within ~1 deg.)
    """
    v = np.asarray(vertex, dtype=float)
    dirs = []
    for arm in (positions_of_arm_a, positions_of_arm_b):
        pts = np.asarray(arm, dtype=float).reshape(-1, len(v))
        if len(pts) == 0:
            raise ValueError("v_angle_deg: an arm has no robots")
        out = pts.mean(axis=0) - v
        axis = principal_axis(pts) if len(pts) >= 2 else out / np.linalg.norm(out)
        if np.dot(axis, out) < 0.0:
            axis = -axis
        dirs.append(axis)
    c = float(np.clip(np.dot(dirs[0], dirs[1]), -1.0, 1.0))
    return math.degrees(math.acos(c))


def line_groups(scenario: Scenario):
    """Follower slots of the groups whose final cost is a line: [(name, slots)], leader left out."""
    out = []
    for g in scenario.groups:
        final = g.plan.switches[-1][1] if g.plan.switches else g.plan.initial
        if scenario.costs[final].kind == "line":
            out.append((g.name, [s for s in g.slots if s != scenario.robots.leader]))
    return out


# ----------------------------------------------------------------------------- the loop


@dataclass
class RunStats:
    seed: int
    steps: int
    reached: int | None
    done: int | None            # first step after which the leader's own controller called its path complete
    end_err: float              # true distance leader -> last waypoint at the end of the run
    links: np.ndarray
    connected: bool
    first_disconnected: int | None
    stuck_robots: list[int]
    stuck_max: int
    wall_min: float
    disk_hits: int
    lead_stall: int
    lead_run: int
    dropped: int
    positions: np.ndarray       # (steps + 1, n, dim)


def run(scenario: Scenario, drop: float = 0.0, drop_mode: str = "command",
        steps: int | None = None) -> RunStats:
    steps = scenario.run.steps if steps is None else steps
    core = WorldCore(scenario)
    n, dim = core.n, scenario.dim
    leader = scenario.robots.leader
    controllers = [Controller(scenario.robot_params(slot)) for slot in range(n)]
    drop_rng = np.random.default_rng([scenario.run.seed, 7])
    d_half = scenario.sensing.robot_diameter / 2
    walls = core.walls
    step_length = scenario.leader_path.step_length

    history = [core.positions.copy()]
    obs = core.observe()
    links = [len(obs.pairs)]
    connected, first_bad = is_connected(n, obs.pairs), None
    if not connected:
        first_bad = 0
    reached = done = None
    goal = np.array(scenario.leader_path.waypoints[-1], dtype=float)
    n_wp = len(scenario.leader_path.waypoints)
    held = np.zeros(n, dtype=int)
    stuck_max = 0
    stuck: set[int] = set()
    wall_min = float(np.min(wall_clearance(core.positions, walls)) - d_half) if len(walls) else math.inf
    disk_hits = lead_stall = lead_run = cur_run = dropped = 0

    for k in range(1, steps + 1):
        moves = np.zeros_like(core.positions)
        skip = drop_rng.random(n) < drop if drop > 0 else np.zeros(n, dtype=bool)
        for slot, controller in enumerate(controllers):
            if skip[slot] and drop_mode == "scan":
                continue
            scan = Scan(slot, k - 1, 0.0, tuple(map(tuple, obs.scans[slot].tolist())),
                        tuple(obs.fixes[slot].tolist()))
            step = controller.decide(decode_scan(encode_scan(scan), dim))
            cmd = decode_command(encode_command(Command(slot, 0, k - 1, step)), dim)
            if not skip[slot]:
                moves[slot] = cmd.step
        dropped += int(skip.sum())
        result = core.move(moves)
        obs = core.observe()
        history.append(core.positions.copy())
        links.append(len(obs.pairs))
        if connected and not is_connected(n, obs.pairs):
            connected, first_bad = False, k
        if reached is None and core.leader_at_end():
            reached = k
        if done is None and controllers[leader].waypoint == n_wp:
            done = k
        # walls holding robots
        want = np.minimum(np.linalg.norm(moves, axis=1), core.max_step)      # the capped command
        got = np.linalg.norm(result.applied_steps, axis=1)
        is_held = result.blocked_by_wall & (want > STUCK_MIN_COMMAND) & (got < STUCK_FRACTION * want)
        held = np.where(is_held, held + 1, 0)
        stuck_max = max(stuck_max, int(held.max()))
        stuck.update(int(i) for i in np.flatnonzero(held >= STUCK_PERIODS))
        if len(walls):
            wall_min = min(wall_min, float(np.min(wall_clearance(core.positions, walls)) - d_half))
        disk_hits += int(result.blocked_by_disk.sum())
        if reached is None and done is None:
            if np.linalg.norm(result.applied_steps[leader]) < 0.5 * step_length:
                lead_stall += 1
                cur_run += 1
                lead_run = max(lead_run, cur_run)
            else:
                cur_run = 0
    end_err = float(np.linalg.norm(core.positions[leader] - goal))
    return RunStats(scenario.run.seed, steps, reached, done, end_err, np.array(links), connected, first_bad,
                    sorted(stuck), stuck_max, wall_min, disk_hits, lead_stall, lead_run, dropped,
                    np.array(history))


def v_measures(scenario: Scenario, stats: RunStats) -> dict:
    groups = line_groups(scenario)
    if len(groups) != 2:
        return {}
    final = stats.positions[-1]
    leader = scenario.robots.leader
    wp = np.array(scenario.leader_path.waypoints, dtype=float)
    travel = wp[-1] - (wp[-2] if len(wp) > 1 else stats.positions[0, leader])
    travel = travel / np.linalg.norm(travel)
    vertex = final[leader]
    angle = v_angle_deg(final[groups[0][1]], final[groups[1][1]], vertex)
    # the same measure while moving: at the step the leader arrived (the arms trail by
    # step_length / gamma per robot there, which narrows the V until the group settles)
    t = stats.reached or stats.done
    moving = (v_angle_deg(stats.positions[t][groups[0][1]], stats.positions[t][groups[1][1]],
                          stats.positions[t][leader]) if t else float("nan"))
    along = final @ travel
    vertex_ok = bool(np.argmax(along) == leader)
    # straightness: worst perpendicular residual of an arm's robots from its fitted line
    resid = 0.0
    for _, slots in groups:
        pts = final[slots]
        if len(pts) >= 2:
            ax = principal_axis(pts)
            rel = pts - pts.mean(axis=0)
            resid = max(resid, float(np.max(np.abs(rel[:, 0] * ax[1] - rel[:, 1] * ax[0]))))
    return {"v_angle": angle, "v_moving": moving, "vertex_ok": vertex_ok, "arm_resid": resid}


# ----------------------------------------------------------------------------- CLI


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-", 1)
            seeds.extend(range(int(a), int(b) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def plot(scenario: Scenario, stats: RunStats, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5.5))
    for (a, b) in scenario.walls:
        ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.5)
    pos = stats.positions
    leader = scenario.robots.leader
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], "-", lw=0.6 if i != leader else 1.4,
                color="C3" if i == leader else "0.6")
    for frac, c in ((0.0, "C0"), (0.25, "C1"), (0.5, "C2"), (0.75, "C4"), (1.0, "C3")):
        t = int(frac * (len(pos) - 1))
        ax.plot(pos[t, :, 0], pos[t, :, 1], "o", ms=3, color=c, label=f"step {t}")
    wp = np.array(scenario.leader_path.waypoints)
    ax.plot(wp[:, 0], wp[:, 1], "x", color="k")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"{scenario.name} seed {stats.seed}")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("scenario")
    p.add_argument("--seeds", default="0-19", help="e.g. 0-19 or 0,3,7-9")
    p.add_argument("--steps", type=int, help="override run.steps")
    p.add_argument("--drop", type=float, default=0.0,
                   help="probability that a robot's command misses a period (robot stays still)")
    p.add_argument("--drop-mode", choices=("command", "scan"), default="command")
    p.add_argument("--arrival", choices=("world", "fix"), default="world",
                   help="world: the leader must be within tolerance of its last waypoint (the "
                        "world's leader_at_end); fix: also accept a leader that stopped on its own "
                        "fix within tolerance + fix_error (marked '*')")
    p.add_argument("--v-target", type=float, help="expected V angle, degrees (V scenarios)")
    p.add_argument("--v-tol", type=float, default=10.0, help="allowed V angle error, degrees")
    p.add_argument("--min-margin", type=float, default=0.2,
                   help="fraction of the steps that must be left when the leader arrives")
    p.add_argument("--plot", type=Path, help="directory for one trajectory PNG per seed")
    p.add_argument("--self-check", action="store_true",
                   help="also run quietswarm.simulate for each seed and assert identical positions")
    args = p.parse_args(argv)

    seeds = parse_seeds(args.seeds)
    base = load_scenario(args.scenario)
    steps = args.steps if args.steps is not None else base.run.steps
    n = base.robots.count
    print(f"# {args.scenario}: {n} robots, {steps} steps (dt_s {base.run.dt_s}: "
          f"{steps * base.run.dt_s:.0f} s real time), drop {args.drop} ({args.drop_mode})")
    has_v = len(line_groups(base)) == 2
    head = (f"{'seed':>4} {'reached':>7} {'done':>5} {'end_err':>7} {'margin':>6} {'links_min':>9} "
            f"{'conn':>5} {'stuck':>5} "
            f"{'stuck_max':>9} {'wall_min':>8} {'disk_hits':>9} {'lead_stall':>10} {'lead_run':>8}")
    if has_v:
        head += f" {'v_angle':>7} {'v_moving':>8} {'vertex_ok':>9} {'arm_resid':>9}"
    print(head)
    fails = 0
    angles = []
    t0 = time.perf_counter()
    for seed in seeds:
        scenario = load_scenario(args.scenario, seed=seed, steps=steps)
        stats = run(scenario, args.drop, args.drop_mode)
        if args.self_check and args.drop == 0:
            from quietswarm.simulation import simulate
            ref = simulate(scenario)
            assert np.array_equal(ref.positions, stats.positions), f"seed {seed}: loop differs from simulate()"
            assert ref.leader_reached_step == stats.reached
        arrived_by_fix = (stats.done is not None and stats.end_err <= scenario.leader_path.tolerance
                          + scenario.sensing.fix_error)
        arrival, mark = stats.reached, ""
        if args.arrival == "fix" and arrival is None and arrived_by_fix:
            arrival, mark = stats.done, "*"
        margin = (1 - arrival / steps) if arrival else float("nan")
        reasons = []
        if arrival is None:
            if stats.done is not None:
                reasons.append(f"leader stopped on its fix {stats.end_err:.2f} from the goal "
                               f"(> tolerance {scenario.leader_path.tolerance})")
            else:
                reasons.append("leader never arrived")
        elif margin < args.min_margin:
            reasons.append(f"margin {margin:.0%} < {args.min_margin:.0%}")
        if not stats.connected:
            reasons.append(f"disconnected at step {stats.first_disconnected}")
        if stats.links.min() < n - 1:
            reasons.append(f"links below {n - 1}")
        row = (f"{seed:>4} {(str(arrival) + mark) if arrival else '-':>7} "
               f"{stats.done if stats.done else '-':>5} {stats.end_err:>7.2f} {margin:>6.0%} "
               f"{int(stats.links.min()):>9} {'yes' if stats.connected else 'NO':>5} "
               f"{len(stats.stuck_robots):>5} {stats.stuck_max:>9} {stats.wall_min:>8.2f} "
               f"{stats.disk_hits:>9} {stats.lead_stall:>10} {stats.lead_run:>8}")
        ok = not reasons
        if has_v:
            vm = v_measures(scenario, stats)
            angles.append(vm["v_angle"])
            row += (f" {vm['v_angle']:>7.1f} {vm['v_moving']:>8.1f} {'yes' if vm['vertex_ok'] else 'NO':>9}"
                    f" {vm['arm_resid']:>9.2f}")
            if args.v_target is not None and abs(vm["v_angle"] - args.v_target) > args.v_tol:
                reasons.append(f"V angle {vm['v_angle']:.1f} not within {args.v_tol} of {args.v_target}")
            if not vm["vertex_ok"]:
                reasons.append("leader is not the V's leading vertex")
            ok = not reasons
        if not ok:
            fails += 1
            row += "   <-- FAIL: " + "; ".join(reasons)
        print(row, flush=True)
        if args.plot:
            args.plot.mkdir(parents=True, exist_ok=True)
            plot(scenario, stats, args.plot / f"{scenario.name}_seed{seed}.png")
    summary = (f"# {len(seeds) - fails}/{len(seeds)} seeds ok (leader reached with margin >= "
               f"{args.min_margin:.0%}, connected, links >= {n - 1})")
    if angles:
        a = np.array(angles)
        summary += f"; V angle mean {a.mean():.1f}, min {a.min():.1f}, max {a.max():.1f}"
    print(summary + f"; {time.perf_counter() - t0:.0f} s")
    return 0 if fails == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
