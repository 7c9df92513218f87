"""Hosts on one machine: network namespaces joined by veth pairs to a bridge (root, iproute2).

The bridge lives in a namespace of its own (the switch), so the machine's own namespace gets
no interface, no address and no route: every address here is private to our namespaces. Each
host's link is its veth pair; its switch end is the cable a fault pulls (`ip link set down`)
or squeezes (`tc ... tbf`, both ends: tbf shapes what leaves an interface). A process runs on a
host through `ip netns exec` and `unshare --uts` (its own hostname, as on a machine of its
own, so the record's joins name their host); both exec, so the process keeps the pid we see.

Everything made is removed on the way out (`with Hosts(...)`, and at exit, on SIGTERM too):
processes first (every pid inside a namespace), then the namespaces, and their veths with them.
"""

from __future__ import annotations

import atexit
import os
import signal
import subprocess
from dataclasses import dataclass, field

SUBNET = "10.231.0"     # /24 inside our own switch; never routed anywhere


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], check=check, capture_output=True, text=True)


@dataclass
class Host:
    name: str               # the hostname its processes see
    netns: str
    address: str
    veth: str               # its end of the link, inside its namespace (eth0)
    cable: str              # the switch's end: what a fault acts on

    def command(self, argv: list[str]) -> list[str]:
        """argv run on this host: in its namespace, under its own hostname."""
        return ["ip", "netns", "exec", self.netns, "unshare", "--uts", "--",
                "sh", "-c", 'hostname "$0" && exec "$@"', self.name, *argv]


@dataclass
class Hosts:
    names: list[str]
    tag: str = field(default_factory=lambda: f"{os.getpid() % 100000}")
    hosts: dict[str, Host] = field(default_factory=dict)
    switch: str = ""
    _made: list[str] = field(default_factory=list)

    def __enter__(self) -> Hosts:
        atexit.register(self.remove)
        self._previous_term = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
        try:
            self._make()
        except BaseException:
            self.remove()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.remove()
        signal.signal(signal.SIGTERM, self._previous_term)

    def _netns(self, name: str) -> str:
        ip("netns", "add", name)
        self._made.append(name)
        ip("-n", name, "link", "set", "lo", "up")
        return name

    def _make(self) -> None:
        self.switch = self._netns(f"qs{self.tag}-switch")
        ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        ip("-n", self.switch, "link", "set", "br0", "up")
        for i, name in enumerate(self.names, start=1):
            ns = self._netns(f"qs{self.tag}-{name}")
            cable = f"p{i}"
            # made in the host's namespace, its peer moved to the switch: names stay short
            ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", cable)
            ip("-n", ns, "link", "set", cable, "netns", self.switch)
            ip("-n", self.switch, "link", "set", cable, "master", "br0", "up")
            address = f"{SUBNET}.{i}"
            ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")
            self.hosts[name] = Host(name, ns, address, "eth0", cable)

    def __getitem__(self, name: str) -> Host:
        return self.hosts[name]

    # ------------------------------------------------------------ faults of the network
    def link(self, name: str, up: bool) -> None:
        """Plug or pull a host's cable (the switch end of its veth)."""
        ip("-n", self.switch, "link", "set", self.hosts[name].cable, "up" if up else "down")

    def squeeze(self, name: str, rate: str | None, burst: str = "16kb", latency: str = "100ms") -> None:
        """Limit a host's link to `rate` (tc's units: 1mbit, 500kbit) both ways; None lifts it."""
        host = self.hosts[name]
        for ns, dev in ((host.netns, host.veth), (self.switch, host.cable)):
            subprocess.run(["tc", "-n", ns, "qdisc", "del", "dev", dev, "root"],
                           capture_output=True)       # none there yet: nothing to remove
            if rate is not None:
                subprocess.run(["tc", "-n", ns, "qdisc", "add", "dev", dev, "root", "tbf",
                                "rate", rate, "burst", burst, "latency", latency],
                               check=True, capture_output=True, text=True)

    # ------------------------------------------------------------ the end
    def pids(self) -> list[int]:
        found = []
        for ns in self._made:
            out = ip("netns", "pids", ns, check=False).stdout
            found += [int(p) for p in out.split()]
        return found

    def remove(self) -> None:
        """Kill every process in our namespaces, then delete them (their veths go with them)."""
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGCONT)     # a stopped process must still die
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        for ns in reversed(self._made):
            ip("netns", "del", ns, check=False)
        self._made.clear()


def _sigterm_as_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def leftovers(tag: str) -> list[str]:
    """Our namespaces still present (a test's check that nothing is left)."""
    out = ip("netns", "list", check=False).stdout.split("\n")
    return [line.split()[0] for line in out if line.startswith(f"qs{tag}-")]
