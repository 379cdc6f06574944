"""The study's SARSA beside Q-learning and a bandit on ``trustlab/VisualRecall-v0``.

Every learner follows the study's protocol on the same env: epsilon-greedy (0.3) by
itself, the instructor's advice (``info["advice"]``) whenever its last reward was
negative (one interaction), 5 runs x 500 steps per instructor; the instructor with the
highest mean final cumulative reward is the one it trusts. Run ``k`` of every learner
has the seed of run ``k`` of ``trustlab experiment --seed S`` (so the sarsa rows are that
experiment's sessions) and draws from its seed tree, so the learners differ only in how
they learn.

- ``sarsa``: the study's learner, the agent's own step (``domain.step``; mu 0.7,
  gamma 0.4, Q in [-0.5, -0.4)), on-policy target ``Q(s', a')``;
- ``q-learning``: the same with the off-policy target ``max_a Q(s', a)``;
- ``bandit``: no state at all, a sample-average value per next cell.

Prints a markdown table (what docs/gym.md shows) and the seconds it took.

    .venv/bin/python bench/gym_compare.py [--runs 5] [--steps 500] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import trustlab.envs  # noqa: F401  (registers the env)
from domain.metrics import STUDY_INSTRUCTORS as INSTRUCTORS
from domain.sarsa import LearnerParams, epsilon_greedy, initial_q
from domain.step import StepDraws, draw_rng, run_seed
from trustlab.envs.visual_recall import study_learner

LEARNERS = ("sarsa", "q-learning", "bandit")


def run(env: gym.Env, learner: str, seed: int, params: LearnerParams) -> dict:
    """One run seeded ``seed``; returns the final cumulative reward, the interactions and the mean energy.

    ``sarsa`` is the agent's own step (``study_learner``); the others draw their choices from the
    same seed tree (step k's explore and random-action draws), so only their updates differ.
    """
    if learner == "sarsa":
        records = study_learner(env, seed, params)
        return {"final": records[-1].cumulative_reward, "interactions": sum(r.asked for r in records),
                "energy": float(np.mean([r.energy_next for r in records]))}
    n = env.action_space.n
    q = initial_q(n, params, draw_rng(seed, 0, "q"))
    values, counts = np.zeros(n), np.zeros(n)  # the bandit's
    s, info = env.reset(seed=seed)

    def choose(state: int, step: int) -> int:
        draws = StepDraws.of(seed, step, n)
        row = values if learner == "bandit" else q[state]
        return epsilon_greedy(row, params.epsilon, draws.explore, draws.random_action)[0]

    a = choose(s, 0)
    total = interactions = 0
    energies = []
    truncated = False
    while not truncated:
        s2, r, _, truncated, info = env.step(a)
        total += int(r)
        energies.append(info["energy"])
        if r < 0:
            a2, interactions = info["advice"], interactions + 1
        else:
            a2 = choose(s2, info["step"])
        if learner == "q-learning":
            q[s, a] += params.mu * (r + params.gamma * q[s2].max() - q[s, a])
        else:
            counts[a] += 1
            values[a] += (r - values[a]) / counts[a]
        s, a = s2, a2
    return {"final": total, "interactions": interactions, "energy": float(np.mean(energies))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    params = LearnerParams()
    started = time.perf_counter()
    results: dict[str, dict[str, list[dict]]] = {}
    for i, instructor in enumerate(INSTRUCTORS):
        env = gym.make("trustlab/VisualRecall-v0", instructor=instructor, max_steps=args.steps)
        for learner in LEARNERS:
            # run k has the seed of run k of an experiment seeded --seed: sarsa's rows are its sessions'
            results.setdefault(learner, {})[instructor] = [
                run(env, learner, run_seed(args.seed, i, k), params) for k in range(args.runs)]
        env.close()
    print(f"{args.runs} runs x {args.steps} steps per learner and instructor, seed {args.seed}\n")
    print("| learner | instructor | mean final reward (std) | interactions per run | mean energy per step |")
    print("| --- | --- | --- | --- | --- |")
    for learner, by_instructor in results.items():
        for instructor, runs in by_instructor.items():
            finals = np.array([r["final"] for r in runs])
            asked = np.mean([r["interactions"] for r in runs])
            energy = np.mean([r["energy"] for r in runs])
            print(f"| {learner} | {instructor} | {finals.mean():+.1f} ({finals.std():.1f}) | {asked:.1f} | "
                  f"{energy:.1f} |")
    print("\n| learner | trusts | margin over the runner-up |")
    print("| --- | --- | --- |")
    for learner, by_instructor in results.items():
        means = {i: np.mean([r["final"] for r in runs]) for i, runs in by_instructor.items()}
        ranked = sorted(means, key=means.get, reverse=True)
        print(f"| {learner} | {ranked[0]} | {means[ranked[0]] - means[ranked[1]]:+.1f} |")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
