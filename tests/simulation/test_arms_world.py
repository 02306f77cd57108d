"""The fast world builder (MjSpec) against PyMJCF, and a compiled world rewritten for new parameters.

"The same model" means every array and option of the compiled ``MjModel`` equal, bit for bit,
and every element name the same; "the same trajectory" means equal arrays, not close ones.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjconsensus.scenarios.examples import example1
from mjconsensus.scenarios.robot_effects import Plant, plant_arms
from mjconsensus.simulation.arms_world import ArmsWorld, build_spec, pymjcf_model
from mjconsensus.simulation.mujoco_engine import simulate_mujoco
from mjconsensus.theory.robot import RobotParams

ROBOTS = Path(__file__).resolve().parents[2] / "examples" / "robots"

# Drawing-only statistics that ArmsWorld.configure leaves as first compiled (its docstring says so).
DRAWING_STATS = {"meansize", "extent", "center"}

OBJECTS = {
    mujoco.mjtObj.mjOBJ_BODY: "nbody",
    mujoco.mjtObj.mjOBJ_JOINT: "njnt",
    mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
    mujoco.mjtObj.mjOBJ_SITE: "nsite",
    mujoco.mjtObj.mjOBJ_CAMERA: "ncam",
    mujoco.mjtObj.mjOBJ_LIGHT: "nlight",
    mujoco.mjtObj.mjOBJ_TENDON: "ntendon",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "nu",
    mujoco.mjtObj.mjOBJ_SENSOR: "nsensor",
}


def _differences(a: mujoco.MjModel, b: mujoco.MjModel, *, skip_stats=()) -> list[str]:
    """Names of the arrays, options, statistics and element names in which two models differ."""
    out = []
    for name in dir(a):
        x = getattr(a, name, None)
        if isinstance(x, np.ndarray):
            y = getattr(b, name)
            if x.shape != y.shape or not np.array_equal(x, y):
                out.append(name)
    for group, skip in (("opt", ()), ("stat", skip_stats)):
        ga, gb = getattr(a, group), getattr(b, group)
        for f in dir(ga):
            if f.startswith("_") or f in skip or callable(getattr(ga, f)):
                continue
            if not np.array_equal(np.asarray(getattr(ga, f)), np.asarray(getattr(gb, f))):
                out.append(f"{group}.{f}")
    for kind, count in OBJECTS.items():
        na = [mujoco.mj_id2name(a, kind, i) for i in range(getattr(a, count))]
        if na != [mujoco.mj_id2name(b, kind, i) for i in range(getattr(b, count))]:
            out.append(f"names of {kind.name}")
    return out


def _random_params(rng) -> RobotParams:
    mass, length = rng.uniform(0.5, 3.0), rng.uniform(0.2, 1.5)
    return RobotParams(
        mass=mass,
        gravity=rng.uniform(0.0, 12.0),
        rotor_inertia=rng.uniform(0.1, 5.0),
        link_inertia=mass * length**2 * rng.uniform(1.0, 3.0),
        com_length=length,
        stiffness=rng.uniform(0.5, 20.0),
    )


@pytest.mark.parametrize("n", [1, 5, 40])  # 40 > 32: two groups of arms
@pytest.mark.slow
def test_fast_world_is_the_pymjcf_world(n):
    p = RobotParams(mass=1.3, gravity=9.7, rotor_inertia=2.1, link_inertia=1.4, com_length=0.7, stiffness=3.3)
    slow = pymjcf_model(p, n, dt=2e-3, integrator="Euler")
    fast = build_spec(p, n, dt=2e-3, integrator="Euler").compile()
    assert _differences(fast, slow) == []


def test_fast_world_is_the_pymjcf_world_with_observers_a_plant_and_unequal_arms():
    rng = np.random.default_rng(3)
    arms = [_random_params(rng) for _ in range(4)]
    arms = [replace(a, gravity=9.8) for a in arms]  # one world, one gravity
    plant = Plant(damping=0.2, frictionloss=0.05, armature=0.1, torque_saturation=40.0)
    kw = dict(dt=1e-3, integrator="RK4", plant=plant, observer=True)
    assert _differences(build_spec(arms, 4, **kw).compile(), pymjcf_model(arms, 4, **kw)) == []


@pytest.mark.slow
def test_fast_world_of_mismatched_arms_is_the_pymjcf_world():
    """What the bench's 1000 mismatched arms are, at 40 arms (two groups): each arm written into the
    spec just before it is attached is the arm PyMJCF writes element by element."""
    sc = example1()
    plant = Plant(mismatch=0.2, seed=7, damping=0.01, torque_saturation=500.0)
    arms = plant_arms((sc.params,) * 40, plant)
    assert len(set(arms)) == 40
    kw = dict(dt=1e-3, integrator="RK4", plant=plant)
    fast, slow = build_spec(arms, 40, **kw).compile(), pymjcf_model(arms, 40, **kw)
    assert _differences(fast, slow) == []
    assert ArmsWorld.from_model(fast, 40).differences(arms, plant) == []


@pytest.mark.slow
def test_fast_world_runs_the_pymjcf_trajectory():
    sc = example1(duration=1.0)
    slow_world = ArmsWorld.from_model(pymjcf_model(sc.params, 5), 5)
    slow, _ = simulate_mujoco(sc, world=slow_world)
    fast, _ = simulate_mujoco(sc, world=ArmsWorld.create(sc.params, 5))
    np.testing.assert_array_equal(fast.joints, slow.joints)
    np.testing.assert_array_equal(fast.torques, slow.torques)


def test_a_rewritten_world_is_the_freshly_built_one():
    rng = np.random.default_rng(11)
    world = ArmsWorld.create(RobotParams(), 7)
    for _ in range(3):
        p = _random_params(rng)
        dt, integrator = float(rng.choice([1e-3, 2e-3])), str(rng.choice(["RK4", "Euler", "implicitfast"]))
        world.configure(p, dt=dt, integrator=integrator)
        fresh = ArmsWorld.create(p, 7, dt=dt, integrator=integrator)
        assert _differences(world.model, fresh.model, skip_stats=DRAWING_STATS) == []


@pytest.mark.slow
def test_a_rewritten_world_is_the_fresh_one_with_unequal_arms_and_a_plant():
    rng = np.random.default_rng(5)
    world = ArmsWorld.create(RobotParams(), 4, observer=True)
    for plant in (Plant(damping=0.3, torque_saturation=25.0), Plant(frictionloss=0.1, armature=0.2), None):
        arms = tuple(replace(_random_params(rng), gravity=9.8) for _ in range(4))
        world.configure(arms, dt=1e-3, integrator="RK4", plant=plant)
        fresh = ArmsWorld.create(arms, 4, plant=plant, observer=True)
        assert _differences(world.model, fresh.model, skip_stats=DRAWING_STATS) == []


def test_a_rewritten_world_runs_the_fresh_trajectory():
    base = example1(duration=1.0)
    p = RobotParams(mass=2.0, gravity=5.0, rotor_inertia=1.1, link_inertia=3.0, com_length=0.5, stiffness=7.0)
    sc = replace(base, params=p)
    world = ArmsWorld.create(base.params, 5)
    simulate_mujoco(base, world=world)  # a case before, on the same world
    reused, _ = simulate_mujoco(sc, world=world)
    fresh, _ = simulate_mujoco(sc)
    np.testing.assert_array_equal(reused.joints, fresh.joints)
    again, _ = simulate_mujoco(base, world=world)  # and back
    np.testing.assert_array_equal(again.joints, simulate_mujoco(base)[0].joints)


def test_a_world_of_another_size_is_refused():
    world = ArmsWorld.create(RobotParams(), 3)
    with pytest.raises(ValueError, match="world has 3 arms, the scenario 5"):
        simulate_mujoco(example1(duration=0.01), world=world)


@pytest.mark.slow
def test_a_world_bound_from_a_model_must_hold_the_scenarios_arms_and_plant():
    """A from_model world is never rewritten: a scenario whose arms or [plant] it does not hold is refused."""
    import mjconsensus as mc

    sc = mc.load(ROBOTS / "realistic_arm.toml", duration=0.01)  # five unequal arms and a plant
    kw = dict(plant=sc.plant, observer=sc.observer)
    world = ArmsWorld.from_model(pymjcf_model(sc.simulated_arms, 5, **kw), 5, observer=sc.observer)
    assert world.differences(sc.simulated_arms, sc.plant) == []
    assert ArmsWorld.for_scenario(sc).differences(sc.simulated_arms, sc.plant) == []
    assert simulate_mujoco(sc, world=world)[0].status == "completed"
    nominal = replace(sc, plant=replace(sc.plant, mismatch=0.0))  # the arms of [agent], not the drawn ones
    with pytest.raises(ValueError, match=r"not the scenario's: arm 1: link mass M \[kg\] is .* in the world"):
        simulate_mujoco(nominal, world=world)
    weaker = replace(sc, plant=replace(sc.plant, torque_saturation=100.0))
    with pytest.raises(ValueError, match=r"torque_saturation \[N m\] is 500 in the world, 100 in the scenario"):
        simulate_mujoco(weaker, world=world)
    damped = replace(sc, plant=replace(sc.plant, damping=0.5))
    with pytest.raises(ValueError, match=r"arm 1: link damping .* \(and 9 more\)"):
        simulate_mujoco(damped, world=world)
