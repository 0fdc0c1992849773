"""Test-wide setup: DDS on loopback, a ROS_DOMAIN_ID of this run's own, and
deterministic property tests (hypothesis derandomized, no example database)."""

import os
import signal

from hypothesis import HealthCheck, settings

#: Domain IDs the tests pick from: 1..101 (on Linux, IDs above 101 outside
#: 215..232 map to UDP ports inside the ephemeral range and may clash).
SAFE_DOMAIN_IDS = range(1, 102)


def test_domain_id(environ, pid: int) -> str:
    """The ROS_DOMAIN_ID of a test run.

    TMKIT_TEST_DOMAIN_ID wins; otherwise an explicitly set ROS_DOMAIN_ID (as
    ``.ci/run`` sets); otherwise one of 1..101 picked from the pid, so that
    parallel runs do not hear each other.

    A pytest-xdist worker ``gwN`` takes the N-th ID after that one (within 1..101), so
    the workers of one run do not hear each other either.
    """
    worker = environ.get("PYTEST_XDIST_WORKER", "")
    offset = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    for var in ("TMKIT_TEST_DOMAIN_ID", "ROS_DOMAIN_ID"):
        value = environ.get(var, "").strip()
        if value:
            if not value.isdigit() or not (0 <= int(value) <= 232):
                raise ValueError(f"{var}={value!r} is not a ROS domain ID (0..232; 1..101 are safe on Linux)")
            if not offset:
                return str(int(value))
            return str(SAFE_DOMAIN_IDS[(int(value) - SAFE_DOMAIN_IDS[0] + offset) % len(SAFE_DOMAIN_IDS)])
    return str(SAFE_DOMAIN_IDS[(pid + offset) % len(SAFE_DOMAIN_IDS)])


test_domain_id.__test__ = False  # a helper, not a test

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# A run started in the background by a non-interactive shell ignores SIGINT, and every
# process it starts would inherit that: the tests that press Ctrl-C on a child (exit
# 130, a recorder that drains its queue) need the default, as in a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ["ROS_DOMAIN_ID"] = test_domain_id(os.environ, os.getpid())

# Property tests are reproducible: the same examples on every run and machine,
# nothing remembered between runs.  `make fuzz` selects the "fuzz" profile.
settings.register_profile(
    "tmkit",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "fuzz",
    derandomize=False,
    database=None,
    deadline=None,
    max_examples=20_000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile(os.environ.get("TMKIT_HYPOTHESIS_PROFILE", "tmkit"))


def _cost_rank(item) -> int:
    """Costliest first: the README's session, then tests that start processes, then slow ones."""
    if item.nodeid.endswith("test_readme_shell_blocks_run_as_pasted"):
        return 0
    if item.get_closest_marker("system") is not None:
        return 1
    return 2 if item.get_closest_marker("slow") is not None else 3


def pytest_collection_modifyitems(config, items):
    """With several workers (``pytest -n``), the costliest tests go first, so that no worker
    is left with a long test at the end while the others idle; the order within a rank is
    the collection's (the same in every worker)."""
    if config.getoption("numprocesses", default=None):
        items.sort(key=_cost_rank)
