"""Learn the protocol's gains through the environment: the cross-entropy method, numpy only.

The policy is the paper's protocol (``mc.env.PaperProtocol``) with the gains of
``a = (a_1, a_2, a_3)`` (``K1 = (0, -a)``, ``K2 = (a, 1)``, as ``[gains] a`` in a scenario file);
the cross-entropy method searches ``log a`` for the shortest time to agreement of Example 1's
arms (link-angle spread below 1e-3 rad from then on, as ``mc.summary`` has it), each candidate
scored by one episode of ``mc.env.load("example1")`` at 100 Hz. Gains that are not Hurwitz are
not run (the protocol cannot agree with them); an episode that does not agree scores the
episode's length plus how far from agreement it ended (``log10(spread / 1e-3)``), so the
search has a slope to follow there too.

Run: python examples/learning/cem_gains.py --figure docs/environments-cem.png
(about 80 episodes of 40 s, a few minutes; ``--iterations 1 --population 3 --duration 2`` for a quick look).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import mjconsensus as mc

TOL_RAD = 1e-3  # mc.summary's agreement tolerance


def episode_score(env, a: np.ndarray) -> tuple[float, float | None]:
    """``(score, time to agreement or None)`` of the protocol with gains ``a`` on one episode."""
    gains = mc.ChainGains(a)
    dt = env.control_timestep()
    length = env.core.n_samples * dt
    if not gains.hurwitz:
        return length + 10.0, None  # cannot agree: worse than any episode that runs
    policy = mc.env.PaperProtocol(gains.K1, gains.K2)
    ts = env.reset()
    spreads = []
    while not ts.last():
        ts = env.step(policy(ts.observation))
        spreads.append(-ts.reward)  # the reward is minus the link-angle spread after the step
    spreads = np.array(spreads)
    if ts.discount == 0.0:  # ended early (diverged or over the torque limit)
        return length + 10.0, None
    bad = np.flatnonzero(~(spreads < TOL_RAD))
    if len(bad) == 0:
        return dt, dt
    if bad[-1] < len(spreads) - 1:
        t = (bad[-1] + 2) * dt  # the spread stays below the tolerance from the step after the last bad one
        return t, t
    return length + float(np.log10(spreads[-1] / TOL_RAD)), None


def cem(iterations: int, population: int, duration: float, seed: int, log=print) -> dict:
    """The search; returns its history (per iteration: the mean gains and the best score so far)."""
    rng = np.random.default_rng(seed)
    env = mc.env.load("example1", duration=duration)
    start = np.asarray(env.core.scenario.gains.a, float)  # the paper's gains: a = (1, 3, 3)
    mean, std = np.log(start), np.full(3, 0.4)
    elite = max(2, population // 4)
    base_score, base_t = episode_score(env, start)
    log(f"paper's gains a = {start.round(3).tolist()}: time to agreement {base_t} s (score {base_score:.3f})")
    history = {"paper": {"a": start.tolist(), "score": base_score, "time_to_agreement_s": base_t}, "iterations": []}
    best = (base_score, start, base_t)
    for it in range(iterations):
        samples = mean + std * rng.standard_normal((population, 3))
        results = [episode_score(env, np.exp(s)) for s in samples]
        scores = np.array([r[0] for r in results])
        order = np.argsort(scores)
        if scores[order[0]] < best[0]:
            best = (float(scores[order[0]]), np.exp(samples[order[0]]), results[order[0]][1])
        top = samples[order[:elite]]
        mean, std = top.mean(axis=0), np.maximum(top.std(axis=0), 0.05)
        history["iterations"].append(
            {
                "iteration": it + 1,
                "scores": scores.tolist(),
                "mean_a": np.exp(mean).tolist(),
                "best_score": best[0],
                "best_a": best[1].tolist(),
                "best_time_to_agreement_s": best[2],
            }
        )
        log(
            f"iteration {it + 1}: best score {best[0]:.3f} (a = {best[1].round(3).tolist()}, "
            f"time to agreement {best[2]} s), median of this population {np.median(scores):.3f}"
        )
    return history


def figure(history: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = history["iterations"]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    for h in its:
        ax.scatter([h["iteration"]] * len(h["scores"]), h["scores"], s=10, color="0.6")
    ax.plot([h["iteration"] for h in its], [h["best_score"] for h in its], "o-", label="best so far")
    ax.axhline(history["paper"]["score"], color="C3", ls="--", label="the paper's gains a = (1, 3, 3)")
    ax.set_xlabel("CEM iteration")
    ax.set_ylabel("time to agreement [s]\n(above the episode length: not agreed)")
    ax.set_title("CEM over the protocol's gains (Example 1, mc.env.load, 100 Hz)")
    ax.legend()
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=8)
    p.add_argument("--population", type=int, default=10)
    p.add_argument("--duration", type=float, default=40.0, help="episode length [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--figure", help="write the progress figure here (PNG)")
    p.add_argument("--json", help="write the history here")
    args = p.parse_args()
    history = cem(args.iterations, args.population, args.duration, args.seed)
    if args.figure:
        figure(history, args.figure)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(history, f, indent=1)


if __name__ == "__main__":
    main()
