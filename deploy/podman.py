"""Real containers with podman (root): the image, and one compose project of a world and its
identical robot replicas (deploy/compose.yaml, podman-compose >= 1.6 for `--scale`).

Podman reads deploy/containers.conf (CONTAINERS_CONF: runc, ulimits, an init), so the
machine's own /etc/containers is left alone. A `Project` removes every container of its own and
its network on the way out (`with`), on failure too.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "deploy" / "containers.conf"
COMPOSE_FILE = ROOT / "deploy" / "compose.yaml"
BASE = "localhost/quietswarm-base:bookworm"
PORT = 7447


def env() -> dict[str, str]:
    return {**os.environ, "CONTAINERS_CONF": str(CONF)}


def podman_compose() -> str | None:
    """The venv's podman-compose (`make deploy-setup` installs it), else one on PATH."""
    here = Path(sys.executable).with_name("podman-compose")
    return str(here) if here.exists() else shutil.which("podman-compose")


def missing_tools() -> list[str]:
    """What a container run needs and this machine lacks (a test skips on any)."""
    missing = [t for t in ("podman", "mmdebstrap") if shutil.which(t) is None]
    if podman_compose() is None:
        missing.append("podman-compose")
    if os.geteuid() != 0:
        missing.append("root")
    return missing


def podman(*args: str, check: bool = True, timeout: float = 120) -> subprocess.CompletedProcess:
    done = subprocess.run(["podman", *args], env=env(), capture_output=True, text=True, timeout=timeout)
    if check and done.returncode != 0:
        raise RuntimeError(f"podman {' '.join(args)}: status {done.returncode}: {done.stderr.strip()[-800:]}")
    return done


def build_image(tag: str, base: str = BASE) -> float:
    """The base image (made once), the wheels, the image; the seconds it all took."""
    t0 = time.monotonic()
    pip = str(Path(sys.executable).with_name("pip"))
    for script in (["deploy/base-image.sh", base], ["deploy/wheelhouse.sh", pip]):
        subprocess.run(script, cwd=ROOT, env=env(), check=True, capture_output=True, timeout=600)
    previous = podman("image", "inspect", "--format", "{{.Id}}", tag, check=False).stdout.strip()
    podman("build", "--quiet", "-f", "deploy/Dockerfile", "--build-arg", f"BASE={base}", "-t", tag, str(ROOT),
           timeout=900)
    if previous and previous != podman("image", "inspect", "--format", "{{.Id}}", tag).stdout.strip():
        podman("rmi", previous, check=False)    # a rebuild left it untagged: ours, of no more use
    return time.monotonic() - t0


@dataclass
class Project:
    """One compose project: a world and robot replicas of one image (deploy/compose.yaml)."""
    name: str
    image: str
    runs: Path                      # mounted at /runs in the world: the record is written there
    scenario: str = "scenarios/open_field.toml"
    steps: int = 300
    join_timeout_s: float = 60.0
    record_name: str = "run.qsrec"
    # The locked bus (deploy/compose.secure.yaml): DIR into the world's container, a copy of its
    # robot.json5 alone into the robots'.
    secure: Path | None = None
    robots: int = 0
    _extra: list[str] = field(default_factory=list)    # containers started outside compose

    @property
    def record(self) -> Path:
        return self.runs / self.record_name

    @property
    def network(self) -> str:
        return f"{self.name}_default"

    def _compose(self, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
        files = ["-f", str(COMPOSE_FILE)]
        if self.secure:
            files += ["-f", str(ROOT / "deploy" / "compose.secure.yaml")]
        e = {**env(), "QS_IMAGE": self.image, "QS_SCENARIO": self.scenario, "QS_STEPS": str(self.steps),
             "QS_RUNS": str(self.runs), "QS_RECORD": self.record_name,
             "QS_JOIN_TIMEOUT": f"{self.join_timeout_s:g}",
             **({"QS_SECURE": str(self.secure), "QS_SECURE_ROBOT": str(self.runs / "robot-material")}
                if self.secure else {})}
        compose = podman_compose()
        if compose is None:
            raise RuntimeError("no podman-compose (make deploy-setup installs it)")
        done = subprocess.run([compose, "--project-name", self.name, *files, *args], cwd=ROOT,
                              env=e, capture_output=True, text=True, timeout=timeout)
        if done.returncode != 0:
            raise RuntimeError(f"podman-compose {' '.join(args)}: status {done.returncode}: "
                               f"{done.stderr.strip()[-800:]}")
        return done

    def __enter__(self) -> Project:
        self.runs.mkdir(parents=True, exist_ok=True)
        self.record.unlink(missing_ok=True)
        if self.secure:
            robots = self.runs / "robot-material"
            robots.mkdir(mode=0o700, exist_ok=True)
            shutil.copy2(self.secure / "robot.json5", robots / "robot.json5")
        return self

    def __exit__(self, *exc) -> None:
        self.remove()

    def up(self, robots: int) -> None:
        """The world and `robots` replicas (more replicas later: a larger count)."""
        self.robots = robots
        self._compose("up", "--detach", "--no-build", "--scale", f"robot={robots}")

    def world(self) -> str:
        return f"{self.name}_world_1"

    def robot(self, i: int) -> str:
        return f"{self.name}_robot_{i}"

    def containers(self) -> list[str]:
        out = podman("ps", "-a", "--filter", f"label=io.podman.compose.project={self.name}",
                     "--format", "{{.Names}}").stdout.split()
        return sorted(out + [c for c in self._extra if c not in out])

    def running(self) -> list[str]:
        out = podman("ps", "--filter", f"label=io.podman.compose.project={self.name}",
                     "--format", "{{.Names}}").stdout.split()
        extra = [c for c in self._extra if podman("container", "exists", c, check=False).returncode == 0
                 and self.state(c)["Running"]]
        return sorted(out + extra)

    def robot_like(self, name: str, *podman_args: str) -> str:
        """One more replica started by hand, with podman flags of its own (say --cpus 0.05)."""
        full = f"{self.name}_{name}"
        podman("run", "--detach", "--name", full, "--network", self.network, *podman_args, self.image,
               "robot", "--connect", f"tcp/world:{PORT}", "--join-timeout", f"{self.join_timeout_s:g}")
        self._extra.append(full)
        return full

    def podman(self, *args: str) -> None:
        podman(*args)

    def podman_kill(self, container: str) -> None:
        podman("kill", container)

    def state(self, container: str) -> dict:
        return json.loads(podman("inspect", "--format", "{{json .State}}", container).stdout)

    def hostname(self, container: str) -> str:
        return podman("inspect", "--format", "{{.Config.Hostname}}", container).stdout.strip()

    def wait(self, container: str, timeout_s: float) -> int | None:
        """The container's exit status once it has ended; None if still running at the deadline."""
        try:
            return int(podman("wait", container, timeout=timeout_s).stdout.strip())
        except subprocess.TimeoutExpired:
            return None

    def up_world_first(self, robots: int, timeout_s: float = 120) -> None:
        """The world alone until it waits for robots, then the replicas: their join timeout
        then counts from a world that is up, however slowly a loaded machine started it."""
        self.up(0)
        deadline = time.monotonic() + timeout_s
        while "world: waiting for" not in self.logs(self.world()):
            if time.monotonic() > deadline or not self.state(self.world())["Running"]:
                raise RuntimeError(f"the world did not come up: {self.logs(self.world())[-800:]}")
            time.sleep(0.2)
        self.up(robots)

    def logs(self, container: str) -> str:
        done = podman("logs", container, check=False)
        return done.stdout + done.stderr

    def remove(self) -> None:
        """Every container of the project and its network, whatever state they are in."""
        for c in self.containers():
            podman("rm", "--force", "--time", "2", c, check=False)
        podman("network", "rm", "--force", self.network, check=False)
        shutil.rmtree(self.runs / "robot-material", ignore_errors=True)
