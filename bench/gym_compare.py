"""The study's SARSA beside Q-learning and a bandit on ``trustlab/VisualRecall-v0``.

Every learner follows the study's protocol on the same env: epsilon-greedy (0.3) by
itself, the instructor's advice (``info["advice"]``) whenever its last reward was
negative (one interaction), 5 runs x 500 steps per instructor; the instructor with the
highest mean final cumulative reward is the one it trusts. Run ``k`` of every learner
sees the same env seed, so the learners differ only in how they learn.

- ``sarsa``: the study's learner, ``services.agent.sarsa`` (mu 0.7, gamma 0.4, Q in
  [-0.5, -0.4)), on-policy target ``Q(s', a')``;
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
from services.agent.sarsa import LearnerParams, epsilon_greedy, initial_q, sarsa_update

INSTRUCTORS = ("reliable", "less-reliable", "random")
LEARNERS = ("sarsa", "q-learning", "bandit")


def run(env: gym.Env, learner: str, env_seed: int, rng: np.random.Generator, params: LearnerParams) -> dict:
    """One run; returns the final cumulative reward, the interactions and the mean energy."""
    n = env.action_space.n
    q = initial_q(n, params, rng)
    values, counts = np.zeros(n), np.zeros(n)  # the bandit's
    s, info = env.reset(seed=env_seed)

    def choose(state: int) -> int:
        row = values if learner == "bandit" else q[state]
        return epsilon_greedy(row, params.epsilon, rng.random(), int(rng.integers(n)))[0]

    a = choose(s)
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
            a2 = choose(s2)
        if learner == "sarsa":
            sarsa_update(q, s, a, r, s2, a2, params)
        elif learner == "q-learning":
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
    for instructor in INSTRUCTORS:
        env = gym.make("trustlab/VisualRecall-v0", instructor=instructor, max_steps=args.steps)
        for learner in LEARNERS:
            results.setdefault(learner, {})[instructor] = [
                run(env, learner, env_seed=int(np.random.SeedSequence([args.seed, k]).generate_state(1)[0]),
                    rng=np.random.default_rng([args.seed, k, LEARNERS.index(learner)]), params=params)
                for k in range(args.runs)
            ]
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
