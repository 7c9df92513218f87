"""The locked bus, attacked: a real world (its router in this process, so the test can see what
got past the router's access control), real Zenoh clients over TLS on loopback, each holding a
real credential it was given by joining, trying everything a slot, a newcomer, an observer and
a stranger must not be able to do. Every success of an attack is counted; all counts must be 0.
Each attack runs twice: with the clients on the world's router, and behind a robot host's
router (`swarm router --secure`), which must hold the same lock where they first touch the bus.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import Counter

import pytest

from quietswarm.processes.ports import free_tcp_port
from quietswarm.security.host_router import locked_router
from quietswarm.security.material import write_material
from swarm_contract import secure_dir as sd
from swarm_contract.scenario import load_scenario
from swarm_contract.wire import (Command, JoinRequest, Refusal, Welcome, decode_bus_table, decode_reply, encode_command,
                                 encode_join_request, encode_welcome)
from swarm_contract.keys import Keys
from swarm_runtime.zenoh_session import (SessionRefused, ZenohArgs, close_session, open_session, reachable,
                                         undeclare_all)
from tests.helpers import ROOT, wait_until
from world_server.locked_bus import UserTable
from world_server.membership import RESERVATION_S
from world_server.world import WorldOptions, WorldServer

N = 8
TENANCIES = 2
PREFIX = "quietswarm"      # the world's keys (its default prefix)


class Client:
    """A Zenoh client of the test, as someone holding some credential (or none)."""

    def __init__(self, endpoint: str, config: str | None, credential=None):
        self.session = open_session(ZenohArgs("client", (endpoint,), (), config, credential))
        self.held: list = []
        self.heard: Counter = Counter()
        self._lock = threading.Lock()

    def listen(self, key: str, tag: str, except_key: str | None = None, local: str = "") -> None:
        """Count what arrives on `key`, but for a wildcard's samples on `except_key` (what this
        client may read) and on keys ending in `local` (its own puts, which Zenoh delivers to
        its own subscribers inside the session, never through the router)."""
        def heard(sample):
            key_expr = str(sample.key_expr)
            if key_expr != except_key and not (local and key_expr.endswith(local)):
                with self._lock:
                    self.heard[tag] += 1
        self.held.append(self.session.declare_subscriber(key, heard))

    def join(self, keys) -> Welcome | Refusal:
        request = encode_join_request(JoinRequest(pid=1, host="test", zid=str(self.session.info.zid())))
        replies = [r.ok.payload.to_bytes() for r in self.session.get(keys.join, payload=request, timeout=5.0)
                   if r.ok is not None]
        assert len(replies) == 1, f"{len(replies)} answers to one join"
        return decode_reply(replies[0])

    def close(self) -> None:
        if self.session is not None:
            undeclare_all(self.held)
            self.held.clear()
            close_session(self.session, 2.0)
            self.session = None


@pytest.fixture(params=["direct", "routed"])
def bus(tmp_path, request):
    """A world on the locked bus with N slots; its router is this process's session. Routed:
    the clients reach it through a robot host's locked router, in this process too."""
    material = tmp_path / "material"
    write_material(material)
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    scenario = load_scenario(ROOT / "scenarios" / "scale.toml", robots=N, steps=5)
    world = WorldServer(scenario, WorldOptions(tmp_path / "bus.qsrec", ZenohArgs("router", listen=(endpoint,)),
                                               secure=material, tenancies=TENANCIES))
    world.open()
    host_router = None
    if request.param == "routed":
        world_endpoint, endpoint = endpoint, f"tcp/127.0.0.1:{free_tcp_port()}"
        host_router = locked_router(ZenohArgs("router", (world_endpoint,), (endpoint,)), material,
                                    world.keys, time.monotonic() + 20, print)
    clients: list[Client] = []

    def client(config=str(material / sd.ROBOT_CONFIG), credential=None) -> Client:
        c = Client(endpoint, config, credential)
        clients.append(c)
        return c
    yield world, client, material, endpoint
    for c in clients:
        c.close()
    if host_router is not None:
        close_session(host_router, 2.0)
    world.close()


def seat_robots(world, client) -> tuple[list[Client], list[Welcome]]:
    """N test clients that join as newcomers and take their slots as real robots would."""
    robots, welcomes = [], []
    for _ in range(N):
        newcomer = client()
        welcome = newcomer.join(world.keys)
        newcomer.close()
        robot = client(credential=welcome.credential)
        robot.held.append(robot.session.liveliness().declare_token(world.keys.robot_alive(welcome.credential.user)))
        robot.listen(world.keys.scan(welcome.slot, welcome.tenancy), "own")
        robots.append(robot)
        welcomes.append(welcome)
    wait_until(lambda: len(world.slots.held()) == N, 15, "every tenancy's token at the world")
    wait_until(lambda: world.scans.listening(world.slots.tenants()), 15, "every robot listening")
    return robots, welcomes


def publish_rounds(world, rounds: int = 5) -> None:
    for seq in range(rounds):
        world.publish(seq, world.core.observe())
        time.sleep(0.05)
    time.sleep(0.5)


def command_for(welcome: Welcome, seq: int = 0) -> bytes:
    return encode_command(Command(welcome.slot, welcome.lease, seq, (0.1, 0.0)))


def test_no_slot_reads_or_steers_another(bus):
    world, client, _material, _endpoint = bus
    keys = world.keys
    robots, welcomes = seat_robots(world, client)
    for i, robot in enumerate(robots):
        for j, other in enumerate(welcomes):
            if j != i:
                for tenancy in range(TENANCIES):     # any tenancy: guessing it is easy
                    robot.listen(keys.scan(other.slot, tenancy), f"cross {j}")
        own = keys.scan(welcomes[i].slot, welcomes[i].tenancy)
        for wildcard in (f"{PREFIX}/**", f"{PREFIX}/slot/**", f"{PREFIX}/slot/*/*/scan", "**"):
            robot.listen(wildcard, "wildcard", except_key=own)
    time.sleep(1.0)
    publish_rounds(world)
    assert all(r.heard["own"] == 5 for r in robots), [r.heard["own"] for r in robots]
    cross_reads = sum(n for r in robots for tag, n in r.heard.items() if tag.startswith("cross"))
    wildcard_reads = sum(r.heard["wildcard"] for r in robots)
    assert (cross_reads, wildcard_reads) == (0, 0)

    # Cross-writes, with the victim's real lease (the strongest forgery), on every tenancy key.
    publishers = [(robot.session.declare_publisher(keys.cmd(other.slot, tenancy)), other)
                  for i, robot in enumerate(robots) for j, other in enumerate(welcomes) if j != i
                  for tenancy in range(TENANCIES)]
    time.sleep(1.0)
    for publisher, victim in publishers:
        publisher.put(command_for(victim, seq=world.inbox.open_seq))
    time.sleep(1.0)
    arrived = world.inbox.close_period(next_seq=world.inbox.open_seq + 1)
    assert (len(publishers), len(arrived), world.drops.counts()) == (N * (N - 1) * TENANCIES, 0, {})
    for publisher, _victim in publishers:
        publisher.undeclare()

    # Own commands do arrive: the lock is not a wall.
    own = [(r.session.declare_publisher(keys.cmd(w.slot, w.tenancy)), w) for r, w in zip(robots, welcomes)]
    wait_until(lambda: all(p.matching_status.matching for p, _ in own), 10, "own command routes")
    for publisher, welcome in own:
        publisher.put(command_for(welcome, seq=world.inbox.open_seq))
    wait_until(lambda: world.inbox.wait_for(world.slots.held, 0.0), 10, "own commands at the world")
    for publisher, _ in own:
        publisher.undeclare()


def test_no_slot_fakes_a_token_or_the_world(bus):
    world, client, _material, _endpoint = bus
    keys = world.keys
    robots, welcomes = seat_robots(world, client)
    # Another slot's tokens, and one of a tenancy not given out yet.
    for i, robot in enumerate(robots):
        other = welcomes[(i + 1) % N]
        for user in (other.credential.user, keys.tenancy_user(other.slot, other.tenancy + 1)):
            robot.held.append(robot.session.liveliness().declare_token(keys.robot_alive(user)))
    # A fake world: a queryable on the join key answering with a welcome of its own.
    fake = dataclasses.replace(welcomes[0], slot=99, lease=1)
    for robot in robots:
        robot.held.append(robot.session.declare_queryable(
            keys.join, lambda q: q.reply(keys.join, encode_welcome(fake))))
    time.sleep(1.5)
    tokens_seen = world.membership._alive
    assert tokens_seen == {w.credential.user for w in welcomes}
    newcomer = client()
    answer = newcomer.join(keys)          # exactly one answer, the world's: every slot is held
    assert isinstance(answer, Refusal) and "slots are held" in answer.reason


def test_strangers_newcomers_and_observers_get_nothing(bus):
    world, client, material, endpoint = bus
    keys = world.keys
    robots, welcomes = seat_robots(world, client)
    refusals = Counter()
    # No credential at all, and a wrong password: no session.
    bare = dataclasses.replace(ZenohArgs("client", (endpoint,)), settings=(
        ("transport/link/tls/root_ca_certificate", f'"{material / sd.CA}"'),))
    for name, args in (("no credential", bare),
                       ("wrong password", dataclasses.replace(
                           ZenohArgs("client", (endpoint,), (), str(material / sd.ROBOT_CONFIG)),
                           credential=dataclasses.replace(welcomes[0].credential, password="guess")))):
        with pytest.raises(SessionRefused):
            open_session(args)
        refusals[name] += 1
    # The newcomer credential beyond the join, and the observer beyond the state.
    newcomer = client()
    observer = client(config=str(material / sd.OBSERVER_CONFIG))
    for c, tag in ((newcomer, "newcomer"), (observer, "observer")):
        for w in welcomes:
            c.listen(keys.scan(w.slot, w.tenancy), tag)
        c.listen(f"{PREFIX}/**", tag, except_key=keys.state if tag == "observer" else None,
                 local="/cmd" if tag == "newcomer" else "")
        c.held.append(c.session.liveliness().declare_token(keys.robot_alive(f"{tag}-token")))
    observer.listen(keys.state, "state")
    publishers = [newcomer.session.declare_publisher(keys.cmd(w.slot, w.tenancy)) for w in welcomes]
    time.sleep(1.0)
    publish_rounds(world)
    for publisher, w in zip(publishers, welcomes):
        publisher.put(command_for(w, seq=world.inbox.open_seq))
    world.session.put(keys.state, b"the run's public state")
    time.sleep(1.0)
    refusals["newcomer read"] += newcomer.heard["newcomer"] == 0
    refusals["observer read"] += observer.heard["observer"] == 0
    assert (newcomer.heard["newcomer"], observer.heard["observer"]) == (0, 0)
    assert observer.heard["state"] == 1           # what an observer may read, it reads
    assert world.inbox.close_period(next_seq=world.inbox.open_seq + 1) == {}
    assert world.membership._alive == {w.credential.user for w in welcomes}
    assert sum(refusals.values()) == 4, refusals


def test_a_slot_given_away_leaves_its_old_credential_nothing(bus):
    world, client, _material, _endpoint = bus
    keys = world.keys
    robots, welcomes = seat_robots(world, client)
    old, old_welcome = robots[0], welcomes[0]
    old.close()                     # its token goes: the slot is vacated
    wait_until(lambda: old_welcome.slot not in world.slots.held(), 10, "the slot vacated")
    newcomer = client()
    given = newcomer.join(keys)
    assert (given.slot, given.tenancy) == (old_welcome.slot, old_welcome.tenancy + 1)
    heir = client(credential=given.credential)
    heir.held.append(heir.session.liveliness().declare_token(keys.robot_alive(given.credential.user)))
    heir.listen(keys.scan(given.slot, given.tenancy), "own")
    # The old credential still opens a session (the router knows it), and reaches nothing.
    thief = client(credential=old_welcome.credential)
    thief.listen(keys.scan(given.slot, given.tenancy), "new scans")
    thief.listen(keys.scan(old_welcome.slot, old_welcome.tenancy), "old scans")
    stolen = thief.session.declare_publisher(keys.cmd(given.slot, given.tenancy))
    stale = thief.session.declare_publisher(keys.cmd(old_welcome.slot, old_welcome.tenancy))
    wait_until(lambda: world.scans.listening(world.slots.tenants()), 10, "the heir listening")
    time.sleep(1.0)
    publish_rounds(world)
    stolen.put(command_for(given, seq=world.inbox.open_seq))
    stale.put(command_for(old_welcome, seq=world.inbox.open_seq))
    time.sleep(1.0)
    assert heir.heard["own"] == 5
    assert (thief.heard["new scans"], thief.heard["old scans"]) == (0, 0)
    assert world.inbox.close_period(next_seq=world.inbox.open_seq + 1) == {}
    assert world.drops.counts().get("wrong_tenancy", 0) == 1    # the old key, refused by its tenancy


def test_only_a_router_gets_the_runs_table(bus, request):
    if request.node.callspec.params["bus"] == "routed":
        pytest.skip("the world's table is asked of the world itself")
    world, client, material, _endpoint = bus
    keys = world.keys
    robots, welcomes = seat_robots(world, client)
    asked = {}
    for name, c in (("slot", robots[0]), ("newcomer", client()),
                    ("observer", client(config=str(material / sd.OBSERVER_CONFIG)))):
        asked[name] = len([r for r in c.session.get(keys.bus_table, timeout=2.0) if r.ok is not None])
    assert asked == {"slot": 0, "newcomer": 0, "observer": 0}
    router = client(config=str(material / sd.ROUTER_CONFIG))
    table = decode_bus_table(next(r for r in router.session.get(keys.bus_table, timeout=5.0)
                                  if r.ok is not None).ok.payload.to_bytes())
    assert (table.slots, table.tenancies) == (N, TENANCIES)
    # what the table lets a host's router derive is what the world handed out
    users = UserTable(keys, table.slots, table.tenancies, table.secret, ())
    assert all(users.credential(w.slot, w.tenancy) == w.credential for w in welcomes)


# ---------------------------------------------------------------- availability: floods, idle sockets, crash loops

def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


def honest_robots(procs, material, endpoint: str, count: int) -> list:
    """Real robot processes (`swarm robot --secure`), holding only what every replica holds."""
    return [procs.start(["robot", "--secure", str(material), "--connect", endpoint, "--join-timeout", "40"])
            for _ in range(count)]


def flood(client, keys, stop: threading.Event, asked: Counter) -> None:
    """Joins as fast as the world answers, from `robot.json5`, never taking a slot."""
    newcomer = client()
    while not stop.is_set():
        request = encode_join_request(JoinRequest(pid=2, host="flood", zid=str(newcomer.session.info.zid())))
        for reply in newcomer.session.get(keys.join, payload=request, timeout=2.0):
            if reply.ok is not None:
                answer = decode_reply(reply.ok.payload.to_bytes())
                asked["welcome" if isinstance(answer, Welcome) else "retry" if answer.retry else "refusal"] += 1


def test_honest_robots_get_their_slots_during_and_after_a_join_flood(bus, procs):
    world, client, material, endpoint = bus
    if endpoint.startswith("tcp/"):
        pytest.skip("the flood is the world's to bear; the routed variant adds nothing but minutes")
    stop, asked = threading.Event(), Counter()
    flooder = threading.Thread(target=flood, args=(client, world.keys, stop, asked), daemon=True)
    flooder.start()
    during = honest_robots(procs, material, endpoint, N // 2)
    time.sleep(3.0)
    stop.set()
    flooder.join(5.0)
    ended = time.monotonic()
    after = honest_robots(procs, material, endpoint, N // 2)
    wait_until(lambda: len(world.slots.held()) == N, 20, "every honest robot in its slot")
    took = time.monotonic() - ended
    # the flood took reservations by the hundred and spent no tenancy
    assert asked["welcome"] >= N and asked["retry"] > 0 and asked["refusal"] == 0, asked
    assert {t.tenancy for t in world.slots.tenants().values()} == {0}
    assert took < 5.0 + 3.0, took        # robot processes start in ~1 s on a busy host too
    assert all(p.poll() is None for p in during + after)


def test_a_crash_looping_replica_uses_up_no_slot(bus):
    """A replica killed between its welcome and its token, again and again: each reservation
    lapses and costs nothing, so the slot's first tenancy is still there for the next robot."""
    world, client, _material, _endpoint = bus
    for _ in range(3 * TENANCIES):
        newcomer = client()
        assert isinstance(newcomer.join(world.keys), Welcome)
        newcomer.close()            # dies before it opens its slot's session
    time.sleep(RESERVATION_S + 0.2)     # they lapse (at the next join)
    robots, welcomes = seat_robots(world, client)
    assert sorted((w.slot, w.tenancy) for w in welcomes) == [(k, 0) for k in range(N)]


def test_a_robot_asking_while_slots_are_reserved_is_told_to_retry(bus):
    world, client, _material, _endpoint = bus
    newcomers = [client() for _ in range(N)]
    assert all(isinstance(c.join(world.keys), Welcome) for c in newcomers)     # every slot reserved
    answer = client().join(world.keys)
    assert isinstance(answer, Refusal) and answer.retry and "retry" in answer.reason
    time.sleep(RESERVATION_S + 0.2)
    assert isinstance(client().join(world.keys), Welcome)


def test_honest_robots_join_during_an_idle_connection_attack(bus, procs):
    """200 TCP connections to the TLS port that never say hello: newcomer sessions still open
    and honest robots take their slots."""
    world, client, material, endpoint = bus
    if endpoint.startswith("tcp/"):
        pytest.skip("the attack is on the world's TLS port")
    import socket
    host, port = endpoint.removeprefix("tls/").rsplit(":", 1)
    idle = [socket.create_connection((host, int(port)), timeout=5) for _ in range(200)]
    try:
        time.sleep(1.0)
        opened = 0
        for _ in range(10):
            c = client()
            opened += c.session is not None
            c.close()
        robots = honest_robots(procs, material, endpoint, N)
        wait_until(lambda: len(world.slots.held()) == N, 30, "every honest robot in its slot")
        assert opened == 10
        assert all(p.poll() is None for p in robots)
    finally:
        for s in idle:
            s.close()


def test_oversized_joins_leave_the_worlds_memory_flat(tmp_path, procs):
    """16 MiB joins, 480 MiB of them, at a world process: its router reassembles none of them
    (messages over the wire's 1 MiB) and the world's memory stays where it was."""
    material = tmp_path / "material"
    write_material(material)
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    world = procs.start(["world", str(ROOT / "scenarios" / "open_field.toml"), "--secure", str(material),
                         "--listen", endpoint, "--record", str(tmp_path / "w.qsrec"), "--quiet"])
    wait_until(lambda: reachable(endpoint), 30, "the world listening")
    newcomer = Client(endpoint, str(material / sd.ROBOT_CONFIG))
    try:
        keys = Keys()
        request = encode_join_request(JoinRequest(pid=1, host="test", zid="z"))
        wait_until(lambda: any(r.ok is not None for r in newcomer.session.get(keys.join, payload=request, timeout=1.0)),
                   30, "the world answering joins")
        before = rss_mb(world.pid)
        payload = b"\x00" * (16 << 20)
        for _ in range(30):
            list(newcomer.session.get(keys.join, payload=payload, timeout=0.5))
        time.sleep(1.0)
        grown = rss_mb(world.pid) - before
        assert isinstance(newcomer.join(keys), (Welcome, Refusal))     # still answering
    finally:
        newcomer.close()
    assert grown < 20, f"the world's memory grew by {grown:.0f} MiB"


def test_a_reservation_spends_its_tenancy_only_with_its_token():
    """The slot table alone: a lapsed reservation gives the same tenancy to the next robot, a
    late token still takes a slot nobody took since, and at most `max_pending` wait at once."""
    from world_server.locked_bus import TenancyPool
    from world_server.slots import SlotTable
    table, pool = SlotTable(3), TenancyPool(3, 2)
    user = lambda slot, tenancy: f"slot-{slot}-{tenancy}"      # noqa: E731
    reserve = lambda: table.reserve(1, "h", False, user, pool.offer, max_pending=2)     # noqa: E731
    first, second = reserve(), reserve()
    assert (first[0], second[0], reserve()) == (0, 1, None)      # two pending at most
    assert table.lapse(-1.0) == [0, 1] and table.pending() == 0
    assert table.confirm("slot-1-0") == (1, dataclasses.replace(second[1], reserved_at=None))   # late, free
    again = reserve()
    assert (again[0], again[1].tenancy) == (0, 0)                # the lapse spent nothing
    assert table.confirm("slot-0-0") is not None
    pool.count(0, 0)
    table.release("slot-0-0")
    assert reserve()[1].tenancy == 1                             # a token spent tenancy 0
    assert table.release("slot-0-1") is None                     # a reservation is not held


def test_a_refusals_retry_is_optional_on_the_wire():
    import msgpack
    from swarm_contract.wire import WireError, encode_refusal
    full, retry = Refusal("all 6 slots are held"), Refusal("every free slot is reserved; retry", retry=True)
    assert msgpack.unpackb(encode_refusal(full)) == {"v": 4, "type": "refusal", "reason": full.reason}
    assert [decode_reply(encode_refusal(r)) for r in (full, retry)] == [full, retry]
    with pytest.raises(WireError):
        decode_reply(msgpack.packb({"v": 4, "type": "refusal", "reason": "x", "retry": False}))


@pytest.fixture(params=["direct", "routed"])
def host_world(tmp_path, request):
    """A world on the locked bus whose robot hosts have their own credentials (--hosts h1:2,h2:3);
    routed: the clients reach it through a robot host's locked router."""
    material = tmp_path / "material"
    write_material(material, robot_hosts={"h1": 2, "h2": 3})
    world_endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    endpoint = world_endpoint if request.param == "direct" else f"tcp/127.0.0.1:{free_tcp_port()}"
    worlds: list[WorldServer] = []
    routers: list = []

    def start() -> WorldServer:
        scenario = load_scenario(ROOT / "scenarios" / "scale.toml", robots=N, steps=5)
        world = WorldServer(scenario, WorldOptions(tmp_path / f"hosts{len(worlds)}.qsrec",
                                                   ZenohArgs("router", listen=(world_endpoint,)),
                                                   secure=material, tenancies=TENANCIES))
        world.open()
        worlds.append(world)
        if endpoint != world_endpoint:
            routers.append(locked_router(ZenohArgs("router", (world_endpoint,), (endpoint,)), material,
                                         world.keys, time.monotonic() + 20, print))
        return world
    yield start, material, endpoint
    for router in routers:
        close_session(router, 2.0)
    for world in worlds:
        world.close()


def host_config(material, host: str) -> str:
    return str(material / sd.HOSTS_DIR / host / sd.ROBOT_CONFIG)


def join_as(c: Client, keys, user: str) -> Welcome | Refusal:
    request = encode_join_request(JoinRequest(pid=1, host="test", zid=str(c.session.info.zid())))
    replies = [r.ok.payload.to_bytes() for r in c.session.get(keys.join_as(user), payload=request, timeout=5.0)
               if r.ok is not None]
    assert len(replies) == 1, f"{len(replies)} answers to one join"
    return decode_reply(replies[0])


def test_a_host_credential_over_its_quota_is_refused(host_world, procs):
    start, material, endpoint = host_world
    world = start()
    keys, clients = world.keys, []
    try:
        h1 = Client(endpoint, host_config(material, "h1"))
        clients.append(h1)
        seated = []
        welcomes = [join_as(h1, keys, sd.host_user("h1")) for _ in range(2)]     # h1's quota, reserved
        assert all(isinstance(w, Welcome) for w in welcomes)
        waiting = join_as(h1, keys, sd.host_user("h1"))     # a reservation may lapse: asking again helps
        assert isinstance(waiting, Refusal) and waiting.retry and "quota of 2" in waiting.reason, waiting
        for welcome in welcomes:    # then held
            seated.append(robot := Client(endpoint, host_config(material, "h1"), welcome.credential))
            robot.held.append(robot.session.liveliness().declare_token(keys.robot_alive(welcome.credential.user)))
        clients += seated
        wait_until(lambda: len(world.slots.held()) == 2, 15, "h1's two robots in their slots")
        over = join_as(h1, keys, sd.host_user("h1"))
        assert isinstance(over, Refusal) and not over.retry and "quota of 2" in over.reason, over
        # h1's slots' own credentials take no new slot at the shared key either
        assert isinstance(answer := seated[0].join(keys), Refusal) and "host's credential" in answer.reason
        # the shared robot.json5 opens no session once the hosts have their own
        with pytest.raises(SessionRefused):
            open_session(ZenohArgs("client", (endpoint,), (), str(material / sd.ROBOT_CONFIG)))
        # another host's robots still join: real robot processes holding only hosts/h2/robot.json5
        h2 = [procs.start(["robot", "--secure", str(material / sd.HOSTS_DIR / "h2"), "--connect", endpoint,
                           "--join-timeout", "30"]) for _ in range(3)]
        wait_until(lambda: len(world.slots.held()) == 5, 20, "h2's three robots in their slots")
        assert sorted(t.via for t in world.slots.tenants().values()) == ["h1", "h1", "h2", "h2", "h2"]
        assert all(p.poll() is None for p in h2)
    finally:
        for c in clients:
            c.close()


def test_a_renewed_hosts_old_credential_opens_no_session(host_world):
    start, material, endpoint = host_world
    old_h1 = sd.credential_of(material / sd.HOSTS_DIR / "h1" / sd.ROBOT_CONFIG)
    untouched = {p: p.read_bytes() for p in (material / sd.ROBOT_CONFIG, material / sd.WORLD_CERT,
                                             material / sd.HOSTS_DIR / "h2" / sd.ROBOT_CONFIG)}
    write_material(material, renew=True, robot_hosts={"h1": None})
    assert all(p.read_bytes() == data for p, data in untouched.items())
    assert sd.host_quotas(material) == {"h1": ("newcomer.h1", 2), "h2": ("newcomer.h2", 3)}
    world = start()
    with pytest.raises(SessionRefused):
        open_session(ZenohArgs("client", (endpoint,), (), host_config(material, "h1"), old_h1))
    for host in ("h1", "h2"):
        c = Client(endpoint, host_config(material, host))
        try:
            assert isinstance(join_as(c, world.keys, sd.host_user(host)), Welcome)
        finally:
            c.close()
