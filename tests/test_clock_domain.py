"""swarm_contract.clock_domain: which robots read the world's own monotonic clock."""

from __future__ import annotations

import subprocess
import sys

from swarm_contract.clock_domain import boot_id, same_clock


def test_processes_on_one_kernel_share_a_boot_id():
    mine = boot_id()
    child = subprocess.run([sys.executable, "-c", "from swarm_contract.clock_domain import boot_id; "
                            "print(boot_id())"], capture_output=True, text=True, check=True)
    assert child.stdout.strip() == mine
    if sys.platform.startswith("linux"):
        assert len(mine) == 36 and same_clock(mine, mine)


def test_an_unknown_or_other_clock_is_never_the_same():
    assert not same_clock("", "")                   # no id on either side: nothing compared
    assert not same_clock("", "a") and not same_clock("a", "")
    assert not same_clock("a", "b")
