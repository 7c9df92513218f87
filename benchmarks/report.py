"""All benchmarks as one Markdown report (for ``make bench``; it writes nothing unless told).

    python -m benchmarks.report                       # Markdown on stdout
    python -m benchmarks.report --out docs/performance.md
    python -m benchmarks.report --quick               # smaller sizes, for a smoke test

Runs the floor against us (benchmarks.swarm_scale's pairs: the bare Zenoh floor and our swarm at
the same N, period and scan size, minutes apart), benchmarks.answer_cpu, benchmarks.noise,
benchmarks.tick, benchmarks.bare_floor, benchmarks.swarm_scale, benchmarks.secure_cost,
benchmarks.run_cpu and benchmarks.memory in turn, each in a child process of its own (so one
benchmark's Zenoh session and threads never share a process with the next one's timings), with
--markdown, and joins their tables under one heading each. Budget on a quiet 2-core machine:
about 20 min (the floor against us), 30 s (the CPU account), 20 s (noise), 1 min (tick), 2.5 min
(bare floor), 6 min (the real swarm), 3 min (the locked bus), 40 s (CPU), 15 s (memory); on a
busy one, plus up to 5 min of waiting for quiet per benchmark (and per N of the bare floor).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import PYTHON, ROOT, load_note

# (title, module, full arguments, --quick arguments). Full runs wait (up to 5 min) for a quiet
# machine and re-run a bare-floor configuration that something else disturbed.
SECTIONS = [
    ("The floor against us: 300, 1,000 and 2,000 robots (issue 23)", "benchmarks.swarm_scale",
     ["--pairs", "300:100", "1000:250", "2000:500", "1000:500", "--steps", "300", "--no-strict", "--memory"],
     ["--pairs", "100:500", "--steps", "20", "--no-strict", "--memory"]),
    ("The CPU account of one answer", "benchmarks.answer_cpu", ["--robots", "300"],
     ["--robots", "50", "--steps", "5", "--repeat", "2"]),
    ("Machine noise", "benchmarks.noise", [], ["--seconds", "2"]),
    ("World tick", "benchmarks.tick", ["--wait-quiet", "300"], ["--sizes", "10", "100", "300", "--contracted", "100"]),
    ("Bare Zenoh floor", "benchmarks.bare_floor", ["--wait-quiet", "300", "--retries", "2"],
     ["--sizes", "20", "50", "--count", "30"]),
    ("The real swarm (scenarios/scale.toml)", "benchmarks.swarm_scale", ["--sizes", "50", "100", "200"],
     ["--sizes", "20", "50", "--periods-ms", "100", "--steps", "40"]),
    ("The locked bus against the open one", "benchmarks.secure_cost", [],
     ["--sizes", "20", "--steps", "40"]),
    ("Where the CPU goes", "benchmarks.run_cpu", [],
     ["--robots", "20", "--settle", "3", "--seconds", "2", "--repeat", "1"]),
    ("Memory per process", "benchmarks.memory", [], ["--instances", "1"]),
]


def run_section(module: str, args: list[str], timeout_s: float = 2400.0) -> str:
    proc = subprocess.run([PYTHON, "-m", module, "--markdown", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout_s, process_group=0)
    if proc.returncode != 0:
        return f"```\n{module} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}\n```\n"
    return proc.stdout


def report(quick: bool = False) -> str:
    parts = [f"_Measured {time.strftime('%Y-%m-%d %H:%M')} with `python -m benchmarks.report"
             f"{' --quick' if quick else ''}`; {load_note()} at the start._\n"]
    for title, module, args, quick_args in SECTIONS:
        print(f"[report] {module} ...", file=sys.stderr, flush=True)
        parts.append(f"## {title}\n\n`python -m {module} {' '.join(quick_args if quick else args)}`\n")
        parts.append(run_section(module, quick_args if quick else args))
    return "\n".join(parts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.report", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, help="write the Markdown here instead of stdout")
    p.add_argument("--quick", action="store_true", help="small sizes: a smoke test, not figures")
    p.add_argument("--preface", type=Path, help="a Markdown file to put before the measured tables")
    p.add_argument("--afterword", type=Path, help="a Markdown file to put after them")
    a = p.parse_args(argv)
    text = report(a.quick)
    if a.preface:
        text = a.preface.read_text() + "\n" + text
    if a.afterword:
        text = text + "\n" + a.afterword.read_text()
    if a.out:
        a.out.write_text(text)
        print(f"[report] wrote {a.out}", file=sys.stderr)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
