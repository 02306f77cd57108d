# The commands the tests start (a few hundred processes) import the package from this tree. Where
# the environment forbids writing bytecode (PYTHONDONTWRITEBYTECODE, as on this project's CI machine)
# each of them would compile every module of it again, about 0.2 s of CPU a process: the first
# writes the tree's __pycache__ (ignored by git), as Python does by default, and the rest read it.
import os

os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

# Choose a headless OpenGL backend (EGL, else OSMesa) before any test module imports mujoco.
from mjconsensus._util.gl import ensure_headless_gl

ensure_headless_gl()

import pytest  # noqa: E402  (after the GL choice, which must precede mujoco's import)
from ci_requirements import require_native  # noqa: E402


@pytest.fixture
def native_controller_required() -> None:
    """For ``ci_requirements.needs_native``: skip without the compiled controller, or fail where CI requires it."""
    require_native()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The modules with the most slow tests first, each module's tests kept together and in order:
    the workers start on the long tests and finish on the short ones, instead of one worker
    running a 20 s test at the end while the other waits."""
    slow: dict[str, int] = {}
    for item in items:
        slow[item.module.__name__] = slow.get(item.module.__name__, 0) + (item.get_closest_marker("slow") is not None)
    first_seen = {name: k for k, name in reversed(list(enumerate(item.module.__name__ for item in items)))}
    items.sort(key=lambda item: (-slow[item.module.__name__], first_seen[item.module.__name__]))


@pytest.fixture(scope="session")
def sweep_cluster():
    """The client of a LocalCluster of two single-threaded worker processes, started once for the
    tests that run sweeps on it (each marked ``xdist_group("sweep_cluster")``, so that they share
    one test worker and so this one cluster) and closed at the end of the session. While it is
    open, :func:`~mjconsensus.studies.sweep_run.dask_client`'s Dask settings (allowed failures,
    non-daemon workers) and its quieted ``distributed`` loggers hold for that test worker's
    later tests too; none of them reads either."""
    from mjconsensus.studies.sweep_run import dask_client

    with dask_client(scheduler=None, workers=2) as client:
        client.wait_for_workers(2, timeout=240)
        yield client
