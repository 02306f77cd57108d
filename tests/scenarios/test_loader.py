"""Scenario files: shipped examples equal the Python factories, every bad input is refused with
a one-line message naming file, field and expected vs found, and the graph/schedule code the
loader relies on holds its properties on random input."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenario_texts import CHAIN

import mjconsensus as mc
from mjconsensus import cli
from mjconsensus.scenarios import examples as scenarios
from mjconsensus.scenarios import loader as config
from mjconsensus.scenarios.loader import ScenarioError, UnknownScenarioError
from mjconsensus.theory.conditions import polynomial_text
from mjconsensus.theory.gains import ChainGains, DiscreteGains
from mjconsensus.theory.graphs import Digraph, roots, source_groups, union
from mjconsensus.theory.robot import RobotParams
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, check_ujqsc, step_segments

PROVENANCE = {"unproven"}  # set by the loader, None on factory-built scenarios


# ---------------------------------------------------------------- field-by-field equality


def assert_same(a, b, where="scenario"):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, f"{where}: shape {a.shape} != {b.shape}"
        assert np.array_equal(a, b), f"{where}: {a} != {b}"
    elif isinstance(a, (ChainGains, DiscreteGains)):
        assert type(a) is type(b), where
        assert_same(a.a if isinstance(a, ChainGains) else a.b, b.a if isinstance(b, ChainGains) else b.b, where)
    elif isinstance(a, Digraph):
        assert a.name == b.name, f"{where}.name"
        assert_same(a.weights, b.weights, f"{where}.weights")
    elif isinstance(a, (PeriodicSchedule, ExplicitSchedule, RandomSchedule)):
        assert type(a) is type(b), where
        for f in fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple) and a and isinstance(a[0], Digraph):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b and type(a) is type(b) or (a == b and isinstance(a, (int, float))), f"{where}: {a!r} != {b!r}"


def assert_scenarios_equal(a, b, *, skip=PROVENANCE):
    assert type(a) is type(b)
    for f in fields(a):
        if f.name not in skip:
            assert_same(getattr(a, f.name), getattr(b, f.name), f.name)


# ---------------------------------------------------------------- shipped files


@pytest.mark.parametrize("name", ["example1", "example2", "example3"])
def test_shipped_file_equals_python_factory(name):
    from_file = mc.load(name)
    assert_scenarios_equal(from_file, scenarios.FACTORIES[name]())
    assert from_file.unproven == ()  # all theorem conditions checked and hold


def test_named_is_the_shipped_files():
    assert sorted(config.shipped()) == ["example1", "example2", "example3"]
    assert_scenarios_equal(mc.load("example2"), scenarios.example2())


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("example1", {"duration": 2.0}),
        ("example1", {"dt": 0.002}),
        ("example2", {"dt": 0.02, "duration": 3.0}),
        ("example3", {"seed": 7}),
        ("example3", {"duration": 12}),
    ],
)
def test_overrides_match_factory_arguments(name, overrides):
    assert_scenarios_equal(mc.load(name, **overrides), scenarios.FACTORIES[name](**overrides))


def test_example3_seed_is_recorded_and_drives_the_draw():
    a, b = mc.load("example3"), mc.load("example3", seed=1)
    assert a.seed == 2014 and b.seed == 1
    assert not np.array_equal(a.x0, b.x0)
    assert np.all(np.abs(a.x0) <= 10)


@pytest.mark.parametrize("name", ["example1", "example2", "example3"])
def test_dumps_round_trip(name):
    sc = mc.load(name)
    text = config.dumps(sc)
    again = config.loads(text)
    assert_scenarios_equal(again, sc, skip=set())
    assert config.dumps(again) == text


def test_unknown_name_is_a_scenario_error_and_a_key_error():
    with pytest.raises(UnknownScenarioError, match=r"unknown scenario 'example9': expected one of example1, "):
        mc.load("example9")
    with pytest.raises(KeyError):
        mc.load("example9")
    with pytest.raises(ValueError):
        config.resolve("nope")


def test_missing_file_names_the_file(tmp_path):
    p = tmp_path / "absent.toml"
    with pytest.raises(ScenarioError, match=r"absent\.toml: scenario file not found"):
        config.resolve(str(p))


# ---------------------------------------------------------------- base files for the rejections


OBSERVER = CHAIN.replace(
    "[[graphs]]\nedges = [[2, 1]]",
    """\
[observer]
C = [1.0, 0.0, 0.0]
K3 = [-3.0, -3.0, -1.0]

[[graphs]]
edges = [[2, 1]]""",
    1,
)

ROBOT = """\
duration = 0.2
dt = 0.001
engine = "reference"

[agent]
kind = "robot"
count = 5
mass = 1.5
gravity = 9.8
rotor_inertia = 3.2
link_inertia = 1.0
com_length = 0.8
stiffness = 2.5

[gains]
roots = [-1.0, [-1.0, 1.0], [-1.0, -1.0]]

[[graphs]]
edges = [[2, 1], [4, 1], [5, 3]]

[[graphs]]
edges = [[1, 5], [2, 3], [2, 4]]

[[graphs]]
edges = [[3, 2], [3, 4], [4, 5]]

[schedule]
kind = "periodic"
dwell = 0.1

[initial]
q_link = [2.5, 1.9, -2.4, 1.57, -3.14]
q_rotor = [1.5, 3.14, -2.6, -1.5, 0.0]
"""

LTI = Path(config.shipped()["example2"]).read_text().replace("duration = 120.0", "duration = 0.5")
DISCRETE = Path(config.shipped()["example3"]).read_text().replace("duration = 160", "duration = 20")

BASES = {"chain": CHAIN, "observer": OBSERVER, "robot": ROBOT, "lti": LTI, "discrete": DISCRETE}


def mutate(base: str, *edits: tuple[str, str]) -> str:
    text = BASES[base]
    for old, new in edits:
        assert old in text, f"{old!r} not in the {base} base file"
        text = text.replace(old, new, 1)
    return text


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("base", sorted(BASES))
def test_bases_are_valid(base, tmp_path):
    sc = config.load_file(write(tmp_path, BASES[base]))
    assert sc.unproven == ()


_THEOREM_HINT = r".*--allow-unproven"
REJECTIONS = {
    # syntax, unknown and missing fields
    "syntax": ("chain", [("order = 3", "order = 3\ncount = = 2")], r"bad\.toml: TOML syntax error: .*line 9"),
    "unknown top": (
        "chain",
        [("duration = 0.2", "duraton = 0.2\nduration = 0.2")],
        r"bad\.toml: duraton: unknown field.*did you mean 'duration'",
    ),
    "unknown agent": (
        "robot",
        [("mass = 1.5", "mass = 1.5\nmas = 2")],
        r"agent\.mas: unknown field.*did you mean 'mass'",
    ),
    "field of another kind": (
        "chain",
        [("order = 3", "order = 3\ntorque_limit = 5.0")],
        r"agent\.torque_limit: unknown field here: 'torque_limit' applies to kind 'robot' only",
    ),
    "misplaced field": (
        "robot",
        [("engine", "torque_limit = 3.0\nengine")],
        r"torque_limit: unknown field here: 'torque_limit' belongs in \[agent\]",
    ),
    "dt in discrete": (
        "discrete",
        [("duration = 20", "duration = 20\ndt = 1")],
        r"dt: .*does not apply to kind 'discrete'",
    ),
    "missing field": (
        "robot",
        [("stiffness = 2.5\n", "")],
        r"bad\.toml: agent\.stiffness: missing: a required field, expected joint stiffness k \[N m/rad\]",
    ),
    "missing section": (
        "chain",
        [('[schedule]\nkind = "periodic"\ndwell = 0.05\n', "")],
        r"bad\.toml: schedule: missing: a required field, expected a table \[schedule\]",
    ),
    "missing observer": (
        "lti",
        [
            ("[observer]\n", ""),
            ("C = [0.0, 0.0, 1.0, 0.0]  # altitude\n", ""),
            ("K3 = [0.3333333333333333, -0.6666666666666666, -6.0, -7.0]  # (1/3, -2/3, -6, -7)\n", ""),
        ],
        r"observer: missing: kind 'lti' needs a table \[observer\] with C and K3",
    ),
    "not a table": (
        "chain",
        [("duration = 0.2", "schedule = 3\nduration = 0.2"), ('[schedule]\nkind = "periodic"\ndwell = 0.05\n', "")],
        r"schedule: expected a table \[schedule\].*found 3",
    ),
    "observer output on robot": (
        "robot",
        [("[gains]", "[observer]\nC = [1.0, 0.0, 0.0, 0.0]\n\n[gains]")],
        r"observer\.C: unknown field here: the arms measure their link angle: C = \(1, 0, 0, 0\) is fixed",
    ),
    "observer on robot measuring joints": (
        "robot",
        [("[gains]", "[observer]\nroots = [-4, -5, -6, -7]\n\n[gains]")],
        r"observer: expected no observer: the arms measure their joints \(sensing.measure = \"joints\"\)",
    ),
    "unknown kind": (
        "chain",
        [('kind = "chain"', 'kind = "chian"')],
        r"agent\.kind: expected one of 'robot', 'chain', 'lti', 'discrete', found string 'chian'",
    ),
    # types and shapes
    "count type": (
        "chain",
        [("count = 3", 'count = "three"')],
        r"agent\.count: expected a whole number of agents, 1\.\.10000, found string 'three'",
    ),
    "gains length": (
        "chain",
        [("a = [2.0, 3.0]", "a = [2.0, 3.0, 1.0]")],
        r"gains\.a: expected a list of 2 numbers \(a_1 \.\. a_2, m - 1 for agent order m = 3\), found a list of 3 items",
    ),
    "gains both": (
        "chain",
        [("a = [2.0, 3.0]", "a = [2.0, 3.0]\nroots = [-1.0, -2.0]")],
        r"gains: expected exactly one of 'a'.*found both",
    ),
    "roots not conjugate": (
        "robot",
        [("[-1.0, -1.0]]", "[-1.0, -2.0]]")],
        r"gains\.roots: expected complex roots in conjugate pairs \(real coefficients\), found \[-1, 1\] without \[-1, -1\]",
    ),
    "A not square": (
        "lti",
        [("  [6.0, 0.0, 0.0, 0.0],\n", "")],
        r"agent\.A: expected a square m x m array.*found a 3x4 array",
    ),
    "B length": (
        "lti",
        [("B = [0.0, 3.0, 0.0, -1.0]", "B = [0.0, 3.0, 0.0]")],
        r"agent\.B: expected a list of 4 numbers \(the single input column B, agent order m = 4\), found a list of 3 items",
    ),
    "C length": ("observer", [("C = [1.0, 0.0, 0.0]", "C = [1.0, 0.0]")], r"observer\.C: expected a list of 3 numbers"),
    "initial rows": (
        "chain",
        [(", [-1.0, 0.5, 0.0]]", "]")],
        r"initial\.x: expected a 3x3 array \(N = 3 agents by order m = 3, or \"random\"\), found a 2x3 array",
    ),
    "initial ragged": (
        "chain",
        [("[-1.0, 0.5, 0.0]]", "[-1.0, 0.5]]")],
        r"initial\.x: expected a 3x3 array .*found 3 rows of lengths 3, 3, 2",
    ),
    "robot initial length": (
        "robot",
        [("q_link = [2.5, 1.9, -2.4, 1.57, -3.14]", "q_link = [2.5, 1.9, -2.4, 1.57]")],
        r"initial\.q_link: expected a list of 5 numbers \(one per agent, N = 5",
    ),
    "estimate without observer": (
        "chain",
        [("[initial]", "[initial]\ns = [[0.0, 0.0, 0.0]]")],
        r"initial\.s: unknown field here: 's' .*needs an observer",
    ),
    "random without seed": (
        "chain",
        [("x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]", 'x = "random"\nrange = [-1.0, 1.0]')],
        r"initial\.seed: missing: entries x are \"random\", expected a seed for them",
    ),
    "random range": (
        "discrete",
        [("range = [-10.0, 10.0]", "range = [10.0, -10.0]")],
        r"initial\.range: expected low < high",
    ),
    "random range too wide": (
        "robot",
        [("q_link = [2.5, 1.9, -2.4, 1.57, -3.14]", 'q_link = "random"\nseed = 1\nrange = [-1e308, 1e308]')],
        r"initial\.range: expected a range whose width high - low is finite .*, found \[-1e\+308, 1e\+308\]",
    ),
    "random keyword case": (
        "robot",
        [("q_link = [2.5, 1.9, -2.4, 1.57, -3.14]", 'q_link = "Random"\nseed = 1\nrange = [-1.0, 1.0]')],
        r"initial\.q_link: expected a list of 5 numbers .* or \"random\", in lower case\), found string 'Random'",
    ),
    "random keyword typo": (
        "chain",
        [("x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]", 'x = "randon"')],
        r"initial\.x: expected a 3x3 array .*or \"random\"\), found string 'randon'",
    ),
    "bool as number": (
        "chain",
        [("dt = 0.01", "dt = true")],
        r"dt: expected a positive time step \[s\], found boolean true",
    ),
    "integrator": (
        "robot",
        [('engine = "reference"', 'engine = "reference"\nintegrator = "RK45"')],
        r"integrator: expected one of 'RK4', 'Euler', 'implicit', 'implicitfast', found string 'RK45'",
    ),
    "engine for chain": (
        "chain",
        [("dt = 0.01", 'dt = 0.01\nengine = "mujoco"')],
        r"engine: expected 'reference' for kind 'chain'",
    ),
    "outputs key": (
        "chain",
        [("[initial]", '[outputs]\nmovie = "a.mp4"\n\n[initial]')],
        r"outputs\.movie: unknown field \(expected one of: summary, trajectory, video, rrd, plot\)",
    ),
    # non-finite and non-positive
    "nan mass": (
        "robot",
        [("mass = 1.5", "mass = nan")],
        r"agent\.mass: expected link mass M \[kg\], finite, found nan",
    ),
    "inf in A": (
        "lti",
        [("[-4.0, -4.0, 0.0, 0.0]", "[inf, -4.0, 0.0, 0.0]")],
        r"agent\.A\[1\]\[0\]: expected a number, finite, found inf",
    ),
    "inf initial": (
        "chain",
        [("[2.0, 0.0, 0.0]", "[2.0, -inf, 0.0]")],
        r"initial\.x\[1\]\[1\]: expected a number, finite, found -inf",
    ),
    "zero mass": (
        "robot",
        [("mass = 1.5", "mass = 0.0")],
        r"agent\.mass: expected link mass M \[kg\], > 0, found 0\.0",
    ),
    "negative rotor inertia": (
        "robot",
        [("rotor_inertia = 3.2", "rotor_inertia = -3.2")],
        r"agent\.rotor_inertia: expected .*> 0, found -3\.2",
    ),
    "link inertia below ML^2": (
        "robot",
        [("link_inertia = 1.0", "link_inertia = 0.5")],
        r"agent\.link_inertia: expected a link inertia about the joint axis of at least M L\^2 = 0\.96 kg m\^2 .*found 0\.5",
    ),
    "tiny rotor inertia": (
        "robot",
        [("rotor_inertia = 3.2", "rotor_inertia = 1e-15")],
        r"agent\.rotor_inertia: expected rotor inertia J \[kg m\^2\], at least 1e-12 \(MuJoCo .*mjMINVAL = 1e-15.*found 1e-15",
    ),
    "tiny link inertia": (
        "robot",
        [("mass = 1.5", "mass = 1e-20"), ("link_inertia = 1.0", "link_inertia = 1e-14")],
        r"agent\.link_inertia: expected link inertia I about the joint axis \[kg m\^2\], at least 1e-12 .*found 1e-14",
    ),
    "zero stiffness": (
        "robot",
        [("stiffness = 2.5", "stiffness = 0")],
        r"agent\.stiffness: expected joint stiffness k \[N m/rad\], > 0, found 0",
    ),
    "negative gravity": (
        "robot",
        [("gravity = 9.8", "gravity = -9.8")],
        r"agent\.gravity: expected gravity g \[m/s\^2\], >= 0, found -9\.8",
    ),
    "zero dt": (
        "chain",
        [("dt = 0.01", "dt = 0.0")],
        r"bad\.toml: dt: expected a positive time step \[s\], found 0\.0",
    ),
    "negative duration": (
        "chain",
        [("duration = 0.2", "duration = -1.0")],
        r"duration: expected a positive duration \[s\], found -1\.0",
    ),
    "duration off grid": (
        "chain",
        [("duration = 0.2", "duration = 0.205")],
        r"duration: expected a whole number of steps of dt = 0\.01 s",
    ),
    "discrete duration": (
        "discrete",
        [("duration = 20", "duration = 20.5")],
        r"duration: expected a whole number of steps, found 20\.5",
    ),
    "torque limit": (
        "robot",
        [("stiffness = 2.5", "stiffness = 2.5\ntorque_limit = -1.0")],
        r"agent\.torque_limit: expected a positive torque",
    ),
    # dwell times
    "dwell below dt": (
        "chain",
        [("dwell = 0.05", "dwell = 0.005")],
        r"schedule\.dwell: expected a dwell time of at least 0\.01 s \(one dt\), found 0\.005",
    ),
    "dwell below min": (
        "chain",
        [("dwell = 0.05", "dwell = 0.05\nmin_dwell = 0.1")],
        r"schedule\.dwell: expected a dwell time of at least 0\.1 s \(the minimum dwell time, Assumption 1\), found 0\.05",
    ),
    "dwell off grid": (
        "chain",
        [("dwell = 0.05", "dwell = 0.055")],
        r"schedule\.dwell: expected a dwell time on the step grid \(switches must fall on a step\), found 0\.055, not a multiple of dt = 0\.01 s",
    ),
    "discrete dwell": (
        "discrete",
        [("dwell = 1 ", "dwell = 1.5 ")],
        r"schedule\.dwell: expected a dwell time on the step grid .*found 1\.5, not a whole number of steps",
    ),
    "explicit dwell below min": (
        "chain",
        [
            (
                'kind = "periodic"\ndwell = 0.05',
                'kind = "explicit"\nmin_dwell = 0.05\nswitches = [[0.0, 1], [0.05, 2], [0.08, 1]]',
            )
        ],
        r"schedule\.switches\[2\]\[0\]: expected a dwell of at least min_dwell = 0\.05 s \(Assumption 1\), found 0\.03 s",
    ),
    "explicit off grid": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0.0, 1], [0.055, 2]]')],
        r"schedule\.switches\[1\]\[0\]: expected a switch time on the step grid .*found 0\.055, not a multiple of dt = 0\.01 s",
    ),
    "explicit not increasing": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0.0, 1], [0.1, 2], [0.1, 1]]')],
        r"schedule\.switches\[2\]\[0\]: expected a time later than the previous switch",
    ),
    "explicit graph number": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0.0, 1], [0.1, 3]]')],
        r"schedule\.switches\[1\]\[1\]: expected a graph number 1\.\.2 .*found 3",
    ),
    "random min dwell": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "random"\nseed = 1\nmin_dwell = 0.001\nmax_dwell = 0.1')],
        r"schedule\.min_dwell: expected a minimum dwell time of at least 0\.01 s",
    ),
    "random max dwell huge": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "random"\nseed = 1\nmin_dwell = 0.05\nmax_dwell = 1e300')],
        r"schedule\.max_dwell: expected a maximum dwell time of at most 1e\+09 steps of dt = 0\.01 s, found 1e\+300",
    ),
    "order graph number": (
        "chain",
        [("dwell = 0.05", "dwell = 0.05\norder = [1, 2, 0]")],
        r"schedule\.order\[2\]: expected a graph number 1\.\.2",
    ),
    # edges
    "edge to missing agent": (
        "robot",
        [("[[3, 2], [3, 4], [4, 5]]", "[[3, 2], [6, 4], [4, 5]]")],
        r"graphs\[2\]\.edges\[1\]\[0\]: expected an agent number 1\.\.5 \(paper numbering; there are 5 agents\), found 6",
    ),
    "edge agent zero": (
        "chain",
        [("edges = [[2, 1]]", "edges = [[2, 0]]")],
        r"graphs\[0\]\.edges\[0\]\[1\]: expected an agent number 1\.\.3 .*found 0",
    ),
    "self-loop": (
        "robot",
        [("[[1, 5], [2, 3], [2, 4]]", "[[1, 5], [3, 3], [2, 4]]")],
        r"graphs\[1\]\.edges\[1\]: .*self-loop on agent 3",
    ),
    "negative weight": (
        "chain",
        [("[[3, 2, 0.5]]", "[[3, 2, -0.5]]")],
        r"graphs\[1\]\.edges\[0\]\[2\]: expected a positive weight, found -0\.5",
    ),
    "edge shape": (
        "chain",
        [("[[3, 2, 0.5]]", "[[3, 2, 0.5, 1]]")],
        r"graphs\[1\]\.edges\[0\]: expected an edge \[receiver, sender\]",
    ),
    "float agent": (
        "chain",
        [("edges = [[2, 1]]", "edges = [[2.0, 1]]")],
        r"graphs\[0\]\.edges\[0\]\[0\]: expected an agent number 1\.\.3 \(paper numbering\), found 2\.0",
    ),
    "duplicate edge": (
        "chain",
        [("edges = [[2, 1]]", "edges = [[2, 1], [2, 1]]")],
        r"graphs\[0\]\.edges\[1\]: duplicate edge 2<-1 \(also graphs\[0\]\.edges\[0\]\)",
    ),
    # controllability, detectability, observer gains
    "uncontrollable": (
        "lti",
        [("B = [0.0, 3.0, 0.0, -1.0]", "B = [0.0, 0.0, 0.0, 1.0]")],
        r"agent\.B: expected \(A, B\) controllable.*found rank 2 < 4",
    ),
    "undetectable lti": (
        "lti",
        [("C = [0.0, 0.0, 1.0, 0.0]", "C = [1.0, 0.0, 0.0, 0.0]")],
        r"observer\.C: expected \(A, C\) detectable \(every mode with Re >= 0 seen in y = C x\), found unobservable mode\(s\) lambda = \(0, 0\)",
    ),
    "undetectable chain": (
        "observer",
        [("C = [1.0, 0.0, 0.0]", "C = [0.0, 0.0, 1.0]")],
        r"observer\.C: expected \(A, C\) detectable.*lambda = \(0, 0, 0\)",
    ),
    "observer not Hurwitz": (
        "lti",
        [("K3 = [0.3333333333333333, -0.6666666666666666, -6.0, -7.0]", "K3 = [0.0, 0.0, 0.0, 0.0]")],
        r"observer\.K3: expected A \+ K3 C to be Hurwitz \(all eigenvalues with Re < 0, as Theorem 2 assumes\), found eigenvalues",
    ),
    "observer not Schur": (
        "discrete",
        [("K6 = [-2.0, -1.5, -0.5, -0.0625]", "K6 = [3.0, 0.0, 0.0, 0.0]")],
        r"observer\.K6: expected A \+ K6 C to be Schur.*found eigenvalues \(.*3",
    ),
    # theorem conditions (refused unless allow_unproven)
    "not Hurwitz, Theorem 1": (
        "robot",
        [("roots = [-1.0, [-1.0, 1.0], [-1.0, -1.0]]", "roots = [1.0, [-1.0, 1.0], [-1.0, -1.0]]")],
        r"gains: Theorem 1 needs all roots of s\^\{m-1\} \+ a_\{m-1\} s\^\{m-2\} \+ \.\.\. \+ a_1 in the open left half-plane \(Hurwitz\); "
        r"with a = \(-2, 0, 1\) the polynomial s\^3 \+ s\^2 - 2 has roots -1-1i, -1\+1i, 1;" + _THEOREM_HINT,
    ),
    "not Hurwitz, Theorem 2": (
        "observer",
        [("a = [2.0, 3.0]", "a = [2.0, -3.0]")],
        r"gains: Theorem 2 needs .*Hurwitz.*s\^2 - 3 s \+ 2" + _THEOREM_HINT,
    ),
    "not Schur, Theorem 3": (
        "discrete",
        [("b = [0.125, 0.75, 1.5]", "b = [0.0, 0.0, 2.0]")],
        r"gains: Theorem 3 \(discrete time\) needs .*Schur.*with b = \(0, 0, 2\) the polynomial s\^3 \+ 2 s\^2 has roots -2, 0, 0;"
        + _THEOREM_HINT,
    ),
    "not UJQSC periodic": (
        "chain",
        [("[[3, 2, 0.5]]", "[[2, 3, 0.5]]")],
        r"schedule: Theorem 1 needs the switching graphs to be uniformly jointly quasi-strongly connected.*"
        r"\(G1, G2\) has no root: the agent groups \{1\} and \{3\}" + _THEOREM_HINT,
    ),
    "not UJQSC order": (
        "chain",
        [("dwell = 0.05", "dwell = 0.05\norder = [1, 1]")],
        r"schedule: .*active in one period \(G1\) has no root",
    ),
    "not UJQSC explicit": (
        "chain",
        [('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0.0, 1]]')],
        r"schedule: .*within the 0\.2 s simulated \(G1\) has no root" + _THEOREM_HINT,
    ),
    "random union without root": (
        "chain",
        [
            ("[[3, 2, 0.5]]", "[[2, 3, 0.5]]"),
            ('kind = "periodic"\ndwell = 0.05', 'kind = "random"\nseed = 1\nmin_dwell = 0.02\nmax_dwell = 0.05'),
        ],
        r"schedule: expected graphs whose union has a root .*found agent groups \{1\} and \{3\}",
    ),
}


@pytest.mark.parametrize("case", sorted(REJECTIONS))
def test_rejection_message(case, tmp_path):
    base, edits, pattern = REJECTIONS[case]
    path = write(tmp_path, mutate(base, *edits))
    with pytest.raises(ScenarioError, match=pattern) as info:
        config.load_file(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    assert info.value.file == str(path)


@pytest.mark.parametrize("case", sorted(REJECTIONS))
def test_rejection_through_cli(case, tmp_path, capsys):
    base, edits, pattern = REJECTIONS[case]
    path = write(tmp_path, mutate(base, *edits))
    assert cli.main(["run", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("mjconsensus: error: " + str(path) + ": ")


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["run", "example9"], r"unknown scenario 'example9'"),
        (["run", "missing.toml"], r"missing\.toml: scenario file not found"),
        (["show", "nope"], r"unknown scenario 'nope'"),
        (["topology", "missing.toml"], r"scenario file not found"),
        (["run", "example3", "--dt", "2"], r"error: example3: --dt 2\.0: unknown field here: .*dt = 1 step"),
        (
            ["run", "example3", "--duration", "2.5"],
            r"error: example3: --duration 2\.5: expected a whole number of steps, found 2\.5",
        ),
        (
            ["run", "example1", "--dt", "0.003", "--engine", "reference"],
            r"error: example1: --dt 0\.003: dt = 0\.003 s does not divide the scenario's dwell time of 0\.1 s "
            r"\(schedule\.dwell\)$",
        ),
        (["run", "."], r"error: \.: expected a scenario file or a shipped name, found a directory"),
        (["show", "dir.toml"], r"error: dir\.toml: expected a scenario file, found a directory"),
    ],
)
def test_cli_bad_names_and_overrides(argv, pattern, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "dir.toml").mkdir()
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert "Traceback" not in err and err.count("\n") == 1
    assert err.startswith("mjconsensus: error: ")
    import re

    assert re.search(pattern, err), err


# ---------------------------------------------------------------- allow_unproven

UNPROVEN = mutate("chain", ("a = [2.0, 3.0]", "a = [-2.0, 3.0]"), ("[[3, 2, 0.5]]", "[[2, 3, 0.5]]"))


def test_allow_unproven_records_every_failed_condition(tmp_path):
    path = write(tmp_path, UNPROVEN)
    with pytest.raises(ScenarioError, match=r"gains: Theorem 1 .*Hurwitz"):
        config.load_file(path)
    sc = config.load_file(path, allow_unproven=True)
    assert len(sc.unproven) == 2
    assert "Hurwitz" in sc.unproven[0] and "s^2 + 3 s - 2" in sc.unproven[0]
    assert "uniformly jointly quasi-strongly connected" in sc.unproven[1]
    assert "UNPROVEN" in config.dumps(sc)


def test_cli_allow_unproven_runs_and_summary_records(tmp_path, capsys):
    path = write(tmp_path, UNPROVEN)
    out_json = tmp_path / "s.json"
    assert cli.main(["run", str(path), "--summary", str(out_json)]) == 2
    assert "--allow-unproven" in capsys.readouterr().err
    assert cli.main(["run", str(path), "--allow-unproven", "--summary", str(out_json)]) in (0, 1)
    s = json.loads(out_json.read_text())
    assert s["scenario"] == "chain-test" and s["engine"] == "reference"
    assert len(s["unproven"]) == 2 and "Theorem 1" in s["unproven"][0]
    assert "theorem condition that does not hold (run allowed by --allow-unproven)" in capsys.readouterr().out


def test_cli_allow_unproven_robot_on_reference_engine(tmp_path):
    text = mutate("robot", ("roots = [-1.0, [-1.0, 1.0], [-1.0, -1.0]]", "a = [1.0, -3.0, 3.0]"))
    path = write(tmp_path, text)
    out_json = tmp_path / "r.json"
    assert cli.main(["run", str(path), "--allow-unproven", "--engine", "reference", "--summary", str(out_json)]) in (
        0,
        1,
    )
    s = json.loads(out_json.read_text())
    assert s["engine"] == "reference" and len(s["unproven"]) == 1 and "Hurwitz" in s["unproven"][0]
    assert len(s["final_q_link"]) == 5


def test_shipped_summary_records_no_unproven_and_the_seed(tmp_path):
    out_json = tmp_path / "e3.json"
    assert cli.main(["run", "example3", "--duration", "10", "--summary", str(out_json)]) == 0
    s = json.loads(out_json.read_text())
    assert s["unproven"] == [] and s["seed"] == 2014 and s["steps"] == 10


# ---------------------------------------------------------------- CLI commands


def test_cli_scenarios_lists_names_and_descriptions(capsys):
    assert cli.main(["scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == ["example1", "example2", "example3"]
    assert "(paper Example 1)" in out[0] and "robot" in out[0]


@pytest.mark.parametrize("name", ["example1", "example3"])
def test_cli_show_prints_a_loadable_file(name, capsys):
    assert cli.main(["show", name]) == 0
    text = capsys.readouterr().out
    assert_scenarios_equal(config.loads(text), mc.load(name), skip=set())


def test_cli_show_unproven_needs_the_flag(tmp_path, capsys):
    path = write(tmp_path, UNPROVEN)
    assert cli.main(["show", str(path)]) == 2
    assert cli.main(["show", str(path), "--allow-unproven"]) == 0
    assert "# UNPROVEN" in capsys.readouterr().out


def test_cli_runs_a_file_by_path_and_writes_outputs_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scen").mkdir()
    text = CHAIN.replace("[initial]", '[outputs]\nsummary = "out/chain.json"\n\n[initial]')
    write(tmp_path / "scen", text, "mine.toml")
    assert cli.main(["run", "scen/mine.toml"]) == 0
    s = json.loads((tmp_path / "out" / "chain.json").read_text())
    assert s["scenario"] == "chain-test" and s["unproven"] == [] and s["steps"] == 20
    # an existing file without the .toml suffix is a path too
    (tmp_path / "scen" / "mine.scenario").write_text(text)
    assert cli.main(["topology", "scen/mine.scenario"]) == 0
    assert "uniformly jointly quasi-strongly connected: yes" in capsys.readouterr().out


def test_topology_reports_a_non_ujqsc_file_instead_of_refusing(tmp_path, capsys):
    path = write(tmp_path, UNPROVEN)
    assert cli.main(["topology", str(path)]) == 0
    assert "quasi-strongly connected: no" in capsys.readouterr().out


def test_engine_from_file_is_the_default(tmp_path):
    from mjconsensus.simulation.runner import default_engine

    assert default_engine(config.load_file(write(tmp_path, ROBOT))) == "reference"
    assert default_engine(mc.load("example1")) == "mujoco"


def test_name_defaults_to_file_stem_and_roots_give_coefficients(tmp_path):
    sc = config.load_file(write(tmp_path, ROBOT, "arms.toml"))
    assert sc.name == "arms" and isinstance(sc.params, RobotParams)
    np.testing.assert_allclose(sc.gains.a, [2.0, 4.0, 3.0])  # (s + 1)(s^2 + 2 s + 2)
    assert np.array_equal(sc.q0[:, 1], np.zeros(5))  # velocities default to zero


def test_polynomial_text():
    assert polynomial_text([1.0, 3.0, 3.0]) == "s^3 + 3 s^2 + 3 s + 1"
    assert polynomial_text([-2.0, 0.0, 1.0]) == "s^3 + s^2 - 2"
    assert polynomial_text([0.5]) == "s + 0.5"


# ---------------------------------------------------------------- properties (hypothesis)

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def edge_lists(draw, max_n=7):
    n = draw(st.integers(1, max_n))
    pairs = [(i, j) for i in range(1, n + 1) for j in range(1, n + 1) if i != j]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=len(pairs))) if pairs else []
    return n, edges


def brute_force_roots(n: int, edges) -> list[int]:
    """0-based nodes from which every node is reachable (edge [i, j] is j -> i)."""
    out_nb = {j: {i for i, jj in edges if jj == j} for j in range(1, n + 1)}
    found = []
    for r in range(1, n + 1):
        seen, stack = {r}, [r]
        while stack:
            for i in out_nb[stack.pop()]:
                if i not in seen:
                    seen.add(i)
                    stack.append(i)
        if len(seen) == n:
            found.append(r - 1)
    return found


def toml_for_graph(n: int, edges) -> str:
    body = CHAIN.replace("count = 3", f"count = {n}").replace(
        "x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]",
        "x = " + str([[float(k), 0.0, 0.0] for k in range(n)]),
    )
    body = body.replace("edges = [[2, 1]]", "edges = " + str([list(e) for e in edges]))
    return body.replace("[[graphs]]\nedges = [[3, 2, 0.5]]\n\n", "")


@FAST
@given(edge_lists())
@pytest.mark.slow
def test_roots_agree_with_brute_force_reachability(g):
    n, edges = g
    graph = Digraph.from_edges(n, edges)
    expected = brute_force_roots(n, edges)
    assert roots(graph) == expected
    assert (len(source_groups(graph.weights)) == 1) == bool(expected)
    # the loader builds the same graph, and refuses it exactly when it has no root
    text = toml_for_graph(n, edges)
    if expected:
        sc = config.loads(text)
        assert np.array_equal(sc.schedule.graphs[0].weights, graph.weights)
    else:
        with pytest.raises(ScenarioError, match="quasi-strongly connected"):
            config.loads(text)
        assert np.array_equal(config.loads(text, allow_unproven=True).schedule.graphs[0].weights, graph.weights)


@st.composite
def rooted_graph_sets(draw):
    """2-4 graphs on n agents whose union has a root: a random spanning tree split among them, plus noise."""
    n = draw(st.integers(2, 6))
    p = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    w = np.zeros((p, n, n))
    for k in range(1, n):  # perm[k] receives from an earlier node of the permutation
        w[rng.integers(p), perm[k], perm[rng.integers(k)]] = 1.0
    noise = rng.random((p, n, n)) < 0.15
    w = np.where(noise, 1.0, w)
    for g in w:
        np.fill_diagonal(g, 0.0)
    return tuple(Digraph(g, name=f"G{k + 1}") for k, g in enumerate(w))


@FAST
@given(rooted_graph_sets(), st.integers(0, 10**6), st.integers(1, 5), st.integers(0, 5))
@pytest.mark.slow
def test_random_schedules_respect_min_dwell_and_are_ujqsc(graphs, seed, lo_q, extra_q):
    dt = 0.01
    lo, hi = lo_q * dt, (lo_q + extra_q) * dt
    sch = RandomSchedule(graphs, seed, lo, hi, dt)
    p = len(graphs)
    horizon = 3 * p * hi + dt
    ivs = sch.intervals(horizon)
    assert ivs[0].start == 0.0
    for a, b in zip(ivs, ivs[1:]):
        assert b.start == a.stop
    dwells = np.array([iv.stop - iv.start for iv in ivs])
    assert np.all(dwells >= lo - 1e-9) and np.all(dwells <= hi + 1e-9)
    starts = np.array([iv.start for iv in ivs]) / dt
    assert np.allclose(starts, np.round(starts), atol=1e-6)  # on the step grid
    rep = check_ujqsc(sch, horizon=horizon)
    assert rep.ujqsc and rep.min_intervals <= 2 * p - 1
    n_steps = int(round(horizon / dt))
    segs = step_segments(sch, n_steps, dt)
    assert segs[0][0] == 0 and segs[-1][1] == n_steps


@FAST
@given(
    st.integers(1, 6),
    st.sampled_from([0.001, 0.01, 0.1, 0.25, 1.0, 3.0]),
    st.integers(0, 10**5),
    st.floats(0.001, 0.999),
    st.data(),
)
def test_periodic_index_at_is_floor_t_over_dwell_mod_p(p, dwell, k, frac, data):
    graphs = tuple(Digraph(np.zeros((2, 2)), name=f"G{i + 1}") for i in range(p))
    t = (k + frac) * dwell
    assert PeriodicSchedule(graphs, dwell).index_at(t) == int(np.floor(t / dwell)) % p
    order = tuple(data.draw(st.lists(st.integers(0, p - 1), min_size=1, max_size=6)))
    assert PeriodicSchedule(graphs, dwell, order).index_at(t) == order[k % len(order)]
    assert PeriodicSchedule(graphs, dwell).index_at(k * dwell) == k % p  # the switching instant itself


@FAST
@given(rooted_graph_sets(), st.integers(1, 5), st.booleans())
@pytest.mark.slow
def test_loaded_periodic_schedules_round_trip(graphs, dwell_steps, observer):
    n = graphs[0].n
    text = [
        f'duration = 0.1\ndt = 0.01\n\n[agent]\nkind = "chain"\ncount = {n}\norder = 3\n',
        "[gains]\nroots = [-1.0, -2.0]\n",
    ]
    if observer:
        text.append("[observer]\nC = [1.0, 0.0, 0.0]\nK3 = [-3.0, -3.0, -1.0]\n")
    for g in graphs:
        text.append("[[graphs]]\nedges = " + str([list(e[:2]) for e in g.edges()]) + "\n")
    text.append(f'[schedule]\nkind = "periodic"\ndwell = {dwell_steps * 0.01!r}\n')
    text.append("[initial]\nx = " + str([[float(i), 0.0, 1.0] for i in range(n)]) + "\n")
    sc = config.loads("\n".join(text), allow_unproven=True)
    assert_scenarios_equal(config.loads(config.dumps(sc), allow_unproven=True), sc, skip=set())
    assert np.array_equal(union(sc.schedule.graphs).weights, union(graphs).weights)
    assert (sc.unproven == ()) == check_ujqsc(sc.schedule).ujqsc


def test_seed_override_needs_a_random_initial_state():
    with pytest.raises(
        ScenarioError,
        match=r"example1: initial\.seed \(overridden\): expected an initial state "
        r"with \"random\" entries",
    ):
        mc.load("example1", seed=3)
    with pytest.raises(TypeError, match="unknown override 'bogus'"):
        mc.load("example1", bogus=1)


# Ends on G2 = {2 <- 1, 3 <- 2}, which has a root by itself: UJQSC even though the last graph holds forever.
EXPLICIT = mutate(
    "chain",
    ('kind = "periodic"\ndwell = 0.05', 'kind = "explicit"\nswitches = [[0.0, 1], [0.1, 2], [0.15, 1], [0.17, 2]]'),
    ("edges = [[3, 2, 0.5]]", "edges = [[3, 2, 0.5], [2, 1]]"),
)


def test_explicit_schedule_loads_and_a_shorter_run_may_stop_before_a_switch(tmp_path):
    sc = config.load_file(write(tmp_path, EXPLICIT))
    assert isinstance(sc.schedule, ExplicitSchedule)
    assert sc.schedule.switch_times == (0.0, 0.1, 0.15, 0.17) and sc.schedule.indices == (0, 1, 0, 1)
    assert sc.unproven == ()
    late = EXPLICIT.replace("[0.17, 2]", "[0.25, 2]")
    with pytest.raises(
        ScenarioError, match=r"schedule\.switches\[3\]\[0\]: expected a switch time before the end of the run"
    ):
        config.load_file(write(tmp_path, late))
    short = config.load_file(write(tmp_path, late), overrides={"duration": 0.12}, allow_unproven=True)
    assert short.duration == 0.12 and short.schedule.switch_times[-1] == 0.25


RANDOM = mutate(
    "robot",
    ('kind = "periodic"\ndwell = 0.1', 'kind = "random"\nseed = 5\nmin_dwell = 0.02\nmax_dwell = 0.05'),
    ("q_link = [2.5, 1.9, -2.4, 1.57, -3.14]", 'q_link = "random"\nseed = 9\nrange = [-3.0, 3.0]'),
)


def test_random_schedule_and_random_robot_state_load(tmp_path):
    sc = config.load_file(write(tmp_path, RANDOM))
    assert isinstance(sc.schedule, RandomSchedule) and sc.schedule.quantum == sc.dt and sc.seed == 9
    expected = np.random.default_rng(9).uniform(-3.0, 3.0, size=5)  # the first (and only) random entry
    assert np.array_equal(sc.q0[:, 0], expected)
    assert_scenarios_equal(config.loads(config.dumps(sc)), sc, skip=set())


@pytest.mark.slow
def test_the_documented_complete_example_loads_and_runs(tmp_path, monkeypatch, capsys):
    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "scenario-files.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```toml\n")[1:]]
    blocks = [b for b in blocks if 'name = "arms-random"' in b]
    assert blocks, "the complete scenario-file example of docs/scenario-files.md is missing"
    path = write(tmp_path, blocks[0], "arms-random.toml")
    sc = config.load_file(path)
    assert sc.name == "arms-random" and sc.kind == "robot" and sc.seed == 2024 and sc.torque_limit == 5000.0
    assert isinstance(sc.schedule, RandomSchedule) and sc.outputs["summary"] == "out/arms-random.json"
    assert sc.schedule.graphs[1].weights[1, 2] == 0.5  # 2 <- 3 with weight 0.5
    # As a user would run it (shortened): every output of its [outputs] table is written.
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", str(path), "--duration", "0.2", "--video-fps", "10", "--no-progress"]) == 0
    assert "arms-random on mujoco: completed" in capsys.readouterr().out
    for name in ("arms-random.json", "arms-random.rrd", "arms-random.png", "arms-random.mp4"):
        assert (tmp_path / "out" / name).stat().st_size > 0


# any TOML value a user might put in a field
toml_values = st.recursive(
    st.one_of(
        st.booleans(),
        st.integers(-10, 10),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from(["", "random", "x", "periodic", "robot"]),
    ),
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["a", "kind", "edges"]), inner, max_size=2)
    ),
    max_leaves=6,
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(["chain", "observer", "robot", "lti", "discrete", "explicit", "random"]),
    st.data(),
    toml_values,
    st.booleans(),
)
@pytest.mark.slow
def test_any_corrupted_field_is_a_scenario_error_never_a_crash(base, data, value, delete):
    import tomllib

    doc = tomllib.loads({**BASES, "explicit": EXPLICIT, "random": RANDOM}[base])
    path = data.draw(st.sampled_from([p for p in _paths(doc) if p]))
    node = doc
    for part in path[:-1]:
        node = node[part]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    try:
        config.from_document(doc, file="fuzz.toml", allow_unproven=data.draw(st.booleans()))
    except ScenarioError as e:
        assert "\n" not in str(e) and str(e).startswith("fuzz.toml: ")


def test_ujqsc_explanation_when_only_the_last_explicit_graph_lacks_a_root(monkeypatch):
    """check_ujqsc may (rightly) count the last graph as holding forever; the message must say so."""
    from mjconsensus.scenarios.conditions import check_conditions
    from mjconsensus.theory import conditions
    from mjconsensus.theory.schedules import UJQSCReport

    sc = config.loads(EXPLICIT.replace("[0.17, 2]", "[0.17, 1]"), allow_unproven=True)
    monkeypatch.setattr(conditions, "check_ujqsc", lambda *a, **k: UJQSCReport(False, None, None, [0], False, 0.2))
    ((field, reason, *_),) = check_conditions(sc)
    assert field == "schedule"
    assert (
        "the last graph, G1, holds from t = 0.17 s on forever and alone has no root: the agent groups {1} and {3}"
        in reason
    )


# ---------------------------------------------------------------- the random schedule's quantum and --dt

RANDOM_CHAIN = mutate(
    "chain",
    ("duration = 0.2", "duration = 2.0"),
    ('kind = "periodic"\ndwell = 0.05', 'kind = "random"\nseed = 3\nmin_dwell = 0.05\nmax_dwell = 0.1'),
)


def test_random_schedule_without_quantum_does_not_change_with_dt(tmp_path):
    """The default quantum is the file's dt: --dt only changes the sampling, not sigma(t) (docs/scenario-files.md)."""
    from mjconsensus.simulation import reference

    path = write(tmp_path, RANDOM_CHAIN)
    runs = [config.load_file(path, overrides={"dt": dt}) for dt in (None, 0.005, 0.001)]
    switches = [[(iv.start, iv.stop, iv.index) for iv in sc.schedule.intervals(2.0)] for sc in runs]
    assert all(sc.schedule.quantum == 0.01 for sc in runs)
    assert switches[1] == switches[0] and switches[2] == switches[0]
    finals = [reference.simulate(sc).states[-1] for sc in runs]
    # The reference is exact at any dt on the switching grid: the same state to rounding.
    for x in finals[1:]:
        np.testing.assert_allclose(x, finals[0], rtol=1e-9, atol=1e-12)


def test_a_dt_that_does_not_divide_the_default_quantum_is_refused(tmp_path):
    path = write(tmp_path, RANDOM_CHAIN)
    with pytest.raises(
        ScenarioError,
        match=r"bad\.toml: dt \(overridden\): dt = 0\.004 s does not divide the scenario's dwell quantum of 0\.01 s "
        r"\(schedule\.quantum \(not given: the file's dt\)\)",
    ):
        config.load_file(path, overrides={"dt": 0.004})


def test_show_then_run_reacts_to_dt_like_the_original(tmp_path):
    path = write(tmp_path, RANDOM_CHAIN)
    copy = write(tmp_path, config.dumps(config.load_file(path)), "copy.toml")
    for dt in (0.005, 0.002):
        a, b = (config.load_file(p, overrides={"dt": dt}).schedule for p in (path, copy))
        assert a.intervals(2.0) == b.intervals(2.0)


@pytest.mark.parametrize(
    "text",
    [
        'arms 🤖 "quoted" \\ tab\t',
        "Ünïcode — émoji 🚀",
        "".join(map(chr, range(1, 0x80))),
        "nul\x00 del\x7f line\u2028sep \U0010ffff",
    ],
)
def test_show_writes_any_name_and_description_as_valid_toml(text, tmp_path, capsys):
    sc = config.loads(CHAIN, allow_unproven=True)
    from dataclasses import replace

    sc = replace(sc, name=text, description=text, outputs={"plot": text + ".png"})
    written = config.dumps(sc)
    assert written.isascii() and not any((ord(c) < 0x20 and c != "\n") or c == "\x7f" for c in written)
    back = config.loads(written)
    assert (back.name, back.description, back.outputs["plot"]) == (text, text, text + ".png")


def test_show_then_run_with_non_ascii_names(tmp_path, capsys):
    path = write(tmp_path, CHAIN.replace('name = "chain-test"', 'name = "arms 🤖"\ndescription = "émoji 🚀"'))
    assert cli.main(["show", str(path)]) == 0
    copy = write(tmp_path, capsys.readouterr().out, "copy.toml")
    assert "\\U0001f916" in copy.read_text(encoding="ascii")  # printable on any terminal encoding
    assert config.load_file(copy).name == "arms 🤖"


def test_link_inertia_equal_to_m_l_squared_is_accepted_despite_rounding(tmp_path):
    """1.5 * 0.8 * 0.8 rounds to 0.9600000000000002: a point-mass link, I = M L^2 = 0.96, must load."""
    assert 1.5 * 0.8 * 0.8 > 0.96
    sc = config.load_file(write(tmp_path, mutate("robot", ("link_inertia = 1.0", "link_inertia = 0.96"))))
    assert sc.params.link_inertia == 0.96
    RobotParams(mass=1.5, com_length=0.8, link_inertia=0.96)
    below = mutate("robot", ("link_inertia = 1.0", "link_inertia = 0.9599999"))
    with pytest.raises(
        ScenarioError,
        match=r"agent\.link_inertia: expected .*at least M L\^2 = 0\.96 kg m\^2 \(to a "
        r"relative 1e-12, for rounding;.*found 0\.9599999",
    ):
        config.load_file(write(tmp_path, below))
    with pytest.raises(ValueError, match="at least M L\\^2"):
        RobotParams(mass=1.5, com_length=0.8, link_inertia=0.9599999)
