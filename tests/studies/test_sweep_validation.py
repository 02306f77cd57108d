"""Validating many cases: the loader runs once per distinct value of each group of axes, yet
every case is judged as if it were loaded alone (same verdicts, seeds, engines; the same
message for a bad case wherever it lies in the grid)."""

from __future__ import annotations

import itertools
import random
import tomllib
from pathlib import Path

import pytest

from mjconsensus.scenarios.fields import ScenarioError
from mjconsensus.scenarios.loader import shipped, with_overrides
from mjconsensus.simulation.runner import default_engine
from mjconsensus.studies.sweep import SweepError, canonical, case_scenario, loads_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"
Q_LINK = [2.5, 1.9, -2.4, 1.57, -3.14]
RANDOM_START = {k: "random" for k in ("q_link", "q_rotor", "dq_link", "dq_rotor")} | {"seed": 1, "range": [-1.0, 1.0]}
GOOD_GAINS = {"roots": [-1.0, -1.0, -1.0]}
BAD_GAINS = {"a": [1.0, -3.0, 3.0]}  # s^3 + 3 s^2 - 3 s + 1: not Hurwitz
EXPLICIT_START = {"q_link": Q_LINK, "q_rotor": Q_LINK, "dq_link": [0.0] * 5, "dq_rotor": [0.0] * 5}


def _toml(value) -> str:
    """A TOML value (inline tables for dicts): JSON's text for strings and numbers."""
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(map(_toml, value)) + "]"
    return canonical(value)


def _grid(dwells, q_links, descriptions) -> str:
    """A sweep of example1 over a model axis, an [initial] axis and a label axis (three groups)."""
    return (
        'base = "example1"\n[grid]\n'
        f'"schedule.dwell" = {canonical(dwells)}\n'
        f'"initial.q_link" = {canonical(q_links)}\n'
        f'"description" = {canonical(descriptions)}\n'
    )


def _alone(sweep, base_doc, label, case):
    """What one case gives loaded alone: its scenario (or ScenarioError) and seeds."""
    sc = case_scenario(base_doc, label, case.fields, allow_unproven=sweep.allow_unproven)
    doc = with_overrides(base_doc, case.fields)
    graphs = [g["seed"] for g in doc.get("graphs", []) if g.get("generate") == "random"]
    return sc, {"initial": sc.seed, "schedule": getattr(sc.schedule, "seed", None), "graphs": graphs}


@pytest.mark.slow
def test_a_grid_of_1e5_cases_matches_each_case_validated_alone():
    dwells = [0.05 * (k + 1) for k in range(20)]
    q_links = [[*Q_LINK[:4], -3.0 + 0.1 * k] for k in range(50)]
    descriptions = [f"variant {k}" for k in range(100)]
    sweep = loads_sweep(_grid(dwells, q_links, descriptions), progress=False)
    assert len(sweep.cases) == 100_000
    assert len({c.case_id for c in sweep.cases}) == 100_000
    base_doc = tomllib.loads(shipped()["example1"].read_text())
    for case in random.Random(22).sample(sweep.cases, 200):
        sc, seeds = _alone(sweep, base_doc, "example1", case)
        assert case.engine == default_engine(sc) and case.seeds == seeds
        point, rest = divmod(case.index, 50 * 100)
        assert case.values == {
            "schedule.dwell": dwells[point],
            "initial.q_link": q_links[rest // 100],
            "description": descriptions[rest % 100],
        }


@pytest.mark.parametrize(
    ("axis", "bad", "where"),
    [
        ("schedule.dwell", -0.1, 3),  # a model rule (a positive dwell)
        ("schedule.dwell", 0.0123, 4),  # a model rule across fields: the dwell is a whole number of dt steps
        ("initial.q_link", [1.0, 2.0], 7),  # an [initial] rule: one angle per agent
        ("description", 42, 9),  # a label rule: a string
    ],
)
def test_a_bad_value_anywhere_in_the_grid_gives_the_message_of_that_case_loaded_alone(axis, bad, where):
    axes = {
        "schedule.dwell": [0.05, 0.1, 0.2, 0.4, 0.8],
        "initial.q_link": [[*Q_LINK[:4], float(k)] for k in range(8)],
        "description": [f"variant {k}" for k in range(10)],
    }
    axes[axis].insert(where, bad)
    text = _grid(axes["schedule.dwell"], axes["initial.q_link"], axes["description"])
    with pytest.raises(SweepError) as refused:
        loads_sweep(text, progress=False)
    # The first case in order with the bad value, loaded alone with the loader's own rules:
    names = list(axes)
    k = names.index(axis)
    later = 1
    for name in names[k + 1 :]:
        later *= len(axes[name])
    index = where * later
    values = {name: axes[name][0] for name in names} | {axis: bad}
    base_doc = tomllib.loads(shipped()["example1"].read_text())
    with pytest.raises(ScenarioError) as alone:
        case_scenario(base_doc, "example1", values, allow_unproven=False)
    describe = ", ".join(f"{n} = {canonical(v)}" for n, v in values.items())
    assert str(refused.value) == f"<sweep>: case {index} ({describe}): {alone.value}"


def test_random_draws_crossed_with_a_grid_match_each_case_alone():
    """[random] draws of the start and the graphs with a grid of gains: seeds and ids from the groups' loads."""
    folder = EXAMPLES / "scenarios"
    text = (
        'base = "arms_random.toml"\n[set]\nduration = 1.0\n[grid]\n'
        "gains = [{ roots = [-1.0, -1.0, -1.0] }, { roots = [-2.0, -2.0, -2.0] }]\n"
        '[random]\ncount = 6\nseed = 5\n"initial.seed" = { integers = [0, 1000000] }\n'
        '"graphs[0].seed" = { integers = [0, 1000000] }\n'
    )
    sweep = loads_sweep(text, folder=folder, progress=False)
    base_doc = tomllib.loads((folder / "arms_random.toml").read_text())
    label = str(folder / "arms_random.toml")
    assert len(sweep.cases) == 12
    for case in sweep.cases:
        sc, seeds = _alone(sweep, base_doc, label, case)
        assert case.seeds == seeds and case.engine == default_engine(sc)
        assert seeds["initial"] == case.values["initial.seed"] and seeds["graphs"] == [case.values["graphs[0].seed"]]


def test_a_sweep_of_one_group_keeps_the_case_ids_of_cases_loaded_alone():
    """With the axes in one group every case's load is its own, so ids are what they always were."""
    import hashlib

    from mjconsensus.scenarios.writer import dumps
    from mjconsensus.studies.sweep import package_version

    # The theorem conditions, judged once per gains and dwell (the mass is not theirs), written
    # into each resolved scenario: an unproven gain's comment in the cases that have it.
    sweep = loads_sweep(
        'base = "example1"\nallow_unproven = true\n[grid]\n"schedule.dwell" = [0.05, 0.1]\n'
        f"gains = {_toml([GOOD_GAINS, BAD_GAINS])}\n" + '"agent.mass" = [1.2, 1.4, 1.5]\n',
        progress=False,
    )
    base_doc = tomllib.loads(shipped()["example1"].read_text())
    unproven = 0
    for case in sweep.cases:
        sc = case_scenario(base_doc, "example1", case.fields, allow_unproven=True)
        text = "\n".join((package_version(), dumps(sc), canonical(case.fields)))
        assert case.case_id == hashlib.sha256(text.encode()).hexdigest()[:16]
        unproven += "# UNPROVEN" in dumps(sc)
    assert unproven == 6


@pytest.mark.parametrize(
    ("base", "grid", "first_bad"),
    [
        # each rule holds with the first case's other values, and not for the last case: (3, a start of 5 arms)
        (
            "arms_random.toml",
            {"agent.count": [5, 3], "initial": [RANDOM_START, EXPLICIT_START]},
            3,
        ),  # [initial] reads the agents' count
        ("example1", {"dt": [0.0025, 0.001], "schedule.dwell": [0.1, 0.0125]}, 3),  # the dwell in whole steps of dt
        # the theorem conditions, judged once per gains (the mass is not theirs): refused at the bad gains
        ("example1", {"agent.mass": [1.2, 1.5], "gains": [GOOD_GAINS, BAD_GAINS]}, 1),
    ],
)
def test_axes_that_a_rule_reads_together_are_judged_together(base, grid, first_bad):
    """Every case loaded alone, in order, the first that fails: the sweep's refusal is its message."""
    path = EXAMPLES / "scenarios" / base if base.endswith(".toml") else shipped()[base]
    label = str(path) if base.endswith(".toml") else base
    base_doc = tomllib.loads(path.read_text())
    expected = None
    for index, point in enumerate(itertools.product(*grid.values())):
        values = dict(zip(grid, point))
        try:
            case_scenario(base_doc, label, values, allow_unproven=False)
        except ScenarioError as e:
            describe = ", ".join(f"{n} = {canonical(v)}" for n, v in values.items())
            expected = f"<sweep>: case {index} ({describe}): {e}"
            break
    text = f'base = "{base}"\n[grid]\n' + "".join(f'"{a}" = {_toml(vs)}\n' for a, vs in grid.items())
    assert expected is not None and expected.startswith(f"<sweep>: case {first_bad} ")
    with pytest.raises(SweepError) as refused:
        loads_sweep(text, folder=EXAMPLES / "scenarios", progress=False)
    assert str(refused.value) == expected


def test_the_validation_bench_reports_both_timings(capsys):
    """The figures docs/sweeps.md quotes come from this module: it validates the grid and times a sample alone."""
    from mjconsensus.studies.validation_bench import main

    main(["--cases", "1000", "--sample", "3", "--distinct", "80"])
    out = capsys.readouterr().out
    assert "load_sweep: 1000 cases validated in" in out and "each case alone:" in out
    assert "distinct models, gains apart: 1000 cases validated in" in out
    assert "distinct models, one group: 80 cases validated in" in out


# A grid in which every case is a model of its own (one group): gains x dwell x graphs, with a
# gain that is not Hurwitz and graphs whose union has no root among the values.
ROOTLESS = [{"edges": [[2, 1]]}, {"edges": [[3, 4]]}, {"edges": [[5, 4]]}]  # 1 -> 2, 4 -> 3, 4 -> 5: two roots


DWELLS = [0.05, 0.1, 0.2, 0.3, 0.5]


def _distinct_models(allow_unproven: bool, gains: list, graphs: list, masses: list | None = None) -> str:
    return (
        f'base = "example1"\nallow_unproven = {str(allow_unproven).lower()}\n[grid]\n'
        f"gains = {_toml(gains)}\n"
        f'"schedule.dwell" = {canonical(DWELLS)}\n'
        f"graphs = {_toml(graphs)}\n" + (f'"agent.mass" = {canonical(masses)}\n' if masses else "")
    )


def _graph_lists(k: int) -> list:
    """``k`` distinct lists of three graphs of example1 (G1 with one edge more or less), all rooted."""
    base = [[[2, 1], [4, 1], [5, 3]], [[1, 5], [2, 3], [2, 4]], [[3, 2], [3, 4], [4, 5]]]
    extra = [[r, s] for r in range(1, 6) for s in range(1, 6) if r != s and [r, s] not in base[0]]
    out = [[{"edges": base[0] + [e]}, {"edges": base[1]}, {"edges": base[2]}] for e in extra]
    return out[:k]


def _judged_afresh(monkeypatch) -> None:
    """From now on no judgement of the gains or the graphs is kept: each case alone is judged anew."""
    import mjconsensus.scenarios.conditions as conditions

    monkeypatch.setattr(conditions, "_PARTS_KEPT", 0)
    conditions._PARTS.clear()


@pytest.mark.parametrize("masses", [None, [1.5, 1.2]], ids=["gains-apart", "one-group"])
def test_a_grid_of_distinct_models_matches_each_case_loaded_alone(monkeypatch, masses):
    """200 (400) cases of distinct models, unproven ones included: the seeds and engines of each case
    loaded alone (with nothing of the sweep's judgements kept), and ids from the groups' loads: the
    gains apart from the rest of the model, unless an [agent] axis joins them (then each case's own)."""
    import hashlib

    from mjconsensus.scenarios.writer import dumps
    from mjconsensus.studies.sweep import package_version

    gains = [GOOD_GAINS, BAD_GAINS, {"roots": [-2.0, -1.0, -1.0]}, {"a": [2.0, 4.0, 3.0]}]
    graphs = [*_graph_lists(9), ROOTLESS]
    sweep = loads_sweep(_distinct_models(True, gains, graphs, masses), progress=False)
    assert len(sweep.cases) == 4 * 5 * 10 * (2 if masses else 1)
    _judged_afresh(monkeypatch)
    base_doc = tomllib.loads(shipped()["example1"].read_text())

    def text(fields) -> str:
        return dumps(case_scenario(base_doc, "example1", fields, allow_unproven=True))

    unproven = 0
    for case in sweep.cases:
        sc, seeds = _alone(sweep, base_doc, "example1", case)
        assert case.engine == default_engine(sc) and case.seeds == seeds
        if masses:
            texts = [dumps(sc)]
        else:  # the model's load (the case's dwell and graphs, the first gains), then the gains' (the first dwell, graphs)
            first = {"schedule.dwell": DWELLS[0], "graphs": graphs[0]}
            texts = [text(case.fields | {"gains": gains[0]}), text(first | {"gains": case.fields["gains"]})]
        digest = hashlib.sha256("\n".join((package_version(), *texts, canonical(case.fields))).encode())
        assert case.case_id == digest.hexdigest()[:16]
        unproven += bool(sc.unproven)
    assert unproven == (5 * 10 + 3 * 5) * (2 if masses else 1)  # the bad gain's 50 cases, the rootless graphs' 15


@pytest.mark.parametrize(
    ("bad_gain_at", "rootless_at", "first"),
    [(0, 4, "Hurwitz"), (1, 4, "UJQSC"), (None, 10, "UJQSC"), (2, None, "Hurwitz")],
)
def test_a_distinct_model_that_fails_a_condition_gives_its_message_loaded_alone(
    monkeypatch, bad_gain_at, rootless_at, first
):
    gains = [GOOD_GAINS, {"roots": [-2.0, -1.0, -1.0]}, {"roots": [-3.0, -1.0, -1.0]}]
    graphs = _graph_lists(10)
    if bad_gain_at is not None:
        gains.insert(bad_gain_at, BAD_GAINS)
    if rootless_at is not None:
        graphs.insert(rootless_at, ROOTLESS)
    text = _distinct_models(False, gains, graphs)
    base_doc = tomllib.loads(shipped()["example1"].read_text())
    grid = {"gains": gains, "schedule.dwell": DWELLS, "graphs": graphs}
    with pytest.raises(SweepError) as refused:
        loads_sweep(text, progress=False)
    _judged_afresh(monkeypatch)
    expected = None
    for index, point in enumerate(itertools.product(*grid.values())):
        values = dict(zip(grid, point))
        try:
            case_scenario(base_doc, "example1", values, allow_unproven=False)
        except ScenarioError as e:
            describe = ", ".join(f"{n} = {canonical(v)}" for n, v in values.items())
            expected = f"<sweep>: case {index} ({describe}): {e}"
            break
    assert expected is not None and first in expected
    assert str(refused.value) == expected


def test_a_sweep_of_more_distinct_models_than_the_limit_is_refused_before_any_is_loaded(monkeypatch):
    """150 x 150 models (every dwell negative: each case would fail) refused by MAX_SCENARIO_LOADS, not a case."""
    from judgements import counting_judgements

    from mjconsensus.simulation.limits import MAX_SCENARIO_LOADS

    judged = counting_judgements(monkeypatch)
    durations = [round(1.0 + 0.01 * k, 2) for k in range(150)]
    dwells = [-0.001 * (k + 1) for k in range(150)]
    assert 150 * 150 > MAX_SCENARIO_LOADS
    text = f'base = "example1"\n[grid]\nduration = {canonical(durations)}\n"schedule.dwell" = {canonical(dwells)}\n'
    with pytest.raises(SweepError) as refused:
        loads_sweep(text, progress=False)
    assert str(refused.value) == (
        f"<sweep>: grid: expected at most {MAX_SCENARIO_LOADS} distinct scenarios to validate (MAX_SCENARIO_LOADS: "
        "each is loaded and judged on its own, a millisecond or two), found 22501 (22500 of the model: duration x "
        "schedule.dwell = 150 x 150); split the sweep into several files (the gains, the start and the labels are "
        "loaded once per value each, the rest of the model once per combination: docs/sweeps.md)"
    )
    assert judged == []
    # The gains are loaded once per value, apart from the rest of the model: 150 x 150 cases are 301 loads.
    gains = [{"roots": [-1.0 - k / 100, -1.0, -1.0]} for k in range(150)]
    text = f'base = "example1"\n[grid]\ngains = {_toml(gains)}\n"schedule.dwell" = {canonical([-d for d in dwells])}\n'
    assert len(loads_sweep(text, progress=False).cases) == 150 * 150
    assert len(judged) == 150 + 150 - 1  # judged once per distinct load: the first case is each group's first
