"""Property: whatever a scenario file holds, the loader returns a valid scenario or raises
ScenarioError with a one-line message, and nothing else, within bounded time and memory.

Files are generated from valid ones (the shipped scenarios and test texts of every kind and
schedule) and mutated at random: values replaced by others of any TOML type or by extreme
numbers, fields from the field reference (``fields.REQUIRED``, ``sections.TOP_FIELDS``,
``sections.AGENT_FIELDS``) added where they do not belong, fields and list entries deleted or
repeated, values wrapped in lists; then the text is encoded as UTF-8 (with or without a
byte-order mark), UTF-16 or Latin-1, truncated, or has a byte flipped.

Memory: the loader is given a budget of :data:`BUDGET` (its own check before it allocates
dense graphs) and the peak that ``tracemalloc`` sees must stay within twice that; time: each
load must take under :data:`SECONDS`.
"""

from __future__ import annotations

import copy
import datetime as dt
import time
import tomllib
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenario_texts import CHAIN
from toml_text import toml_text

from mjconsensus.scenarios import loader, sections
from mjconsensus.scenarios.fields import REQUIRED, ScenarioError
from mjconsensus.scenarios.types import Scenario
from mjconsensus.theory.schedules import n_steps

BUDGET = 128 * 2**20  # bytes the loader may plan for dense graphs in these tests
SECONDS = 10.0  # CPU seconds: a load of a file this small takes milliseconds; seconds mean a loop without end

_EXPLICIT = CHAIN.replace('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0, 1], [0.05, 2]]')
_RANDOM = CHAIN.replace(
    'kind = "periodic"\ndwell = 0.05', 'kind = "random"\nseed = 3\nmin_dwell = 0.02\nmax_dwell = 0.05'
).replace("edges = [[2, 1]]", "edges = [[2, 1], [3, 1]]")
BASES = [tomllib.loads(text) for text in (CHAIN, _EXPLICIT, _RANDOM)] + [
    tomllib.loads(path.read_text()) for path in loader.shipped().values()
]
FIELD_NAMES = sorted(set(REQUIRED) | set(sections.TOP_FIELDS) | set(sections.AGENT_FIELDS))
WORDS = ["random", "periodic", "explicit", "robot", "chain", "lti", "discrete", "RK4", "mujoco", "reference", ""]

scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, 2, 3, 10_000, 10_001, -1, 2**63 - 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 1e-12, 0.001, 0.1, 1.0, 1e9]),
    st.text(st.characters(exclude_categories=("Cs",)), max_size=12),
    st.sampled_from(WORDS),
    st.datetimes(min_value=dt.datetime(1, 1, 1), max_value=dt.datetime(9999, 1, 1)),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(FIELD_NAMES) | st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


def _places(node, path=()):
    """Every (container, key) in the document, the top level first."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in items:
        yield node, key
        yield from _places(child, (*path, key))


def _tables(node):
    if isinstance(node, dict):
        yield node
    for child in node.values() if isinstance(node, dict) else node if isinstance(node, list) else ():
        yield from _tables(child)


@st.composite
def mutated_documents(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 4))):
        places = list(_places(doc))
        op = draw(st.sampled_from(["replace", "delete", "insert", "scale", "wrap", "repeat"]))
        if op == "insert":
            table = draw(st.sampled_from(list(_tables(doc))))
            table[draw(st.sampled_from(FIELD_NAMES))] = draw(values)
            continue
        if not places:
            continue
        container, key = draw(st.sampled_from(places))
        old = container[key]
        if op == "replace":
            container[key] = draw(values)
        elif op == "delete":
            del container[key]
        elif op == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            container[key] = old * draw(st.sampled_from([-1, 0, 1e-300, 1e300, 10_000, 3]))
        elif op == "wrap":
            container[key] = [old]
        elif op == "repeat" and isinstance(old, list) and old:
            container[key] = old * draw(st.integers(2, 40))
    return doc


@st.composite
def encoded_files(draw):
    text = toml_text(draw(mutated_documents()))
    how = draw(st.sampled_from(["utf-8"] * 6 + ["utf-8-sig", "utf-16", "latin-1", "truncate", "flip"]))
    if how in ("utf-8", "utf-8-sig", "utf-16"):
        return text.encode(how)
    if how == "latin-1":
        return (text + "# caf\u00e9\n").encode("latin-1", "replace")
    data = text.encode()
    k = draw(st.integers(0, max(0, len(data) - 1)))
    return data[:k] if how == "truncate" else data[:k] + bytes([draw(st.integers(0, 255))]) + data[k + 1 :]


@pytest.fixture(scope="module")
def scenario_path(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz") / "scenario.toml"


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=encoded_files(), allow_unproven=st.booleans())
@pytest.mark.slow
def test_any_file_loads_or_is_refused_in_one_line(data, allow_unproven, scenario_path, monkeypatch_module):
    scenario_path.write_bytes(data)
    tracemalloc.start()
    start = time.process_time()  # CPU time: a busy machine does not stretch it as it does wall time
    try:
        sc = loader.load_file(scenario_path, allow_unproven=allow_unproven)
    except ScenarioError as e:
        message = str(e)
        assert message and "\n" not in message and message.startswith(str(scenario_path))
    else:
        assert isinstance(sc, Scenario) and sc.n_agents >= 1
        assert n_steps(sc.duration, 1 if sc.kind == "discrete" else sc.dt) >= 1
        assert allow_unproven or not sc.unproven
    finally:
        elapsed = time.process_time() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert elapsed < SECONDS
    assert peak < 2 * BUDGET


@pytest.fixture(scope="module")
def monkeypatch_module():
    """The loader's memory budget, for the module (hypothesis runs one test many times)."""
    mp = pytest.MonkeyPatch()
    mp.setattr(sections, "memory_limit", lambda: BUDGET)
    yield mp
    mp.undo()
