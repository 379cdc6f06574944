"""The study's SARSA beside Q-learning and a bandit on ``trustlab/VisualRecall-v0``.

Every learner follows the study's protocol on the same env, the agent's learning loop
(``study_learner``): epsilon-greedy (0.3) by itself, the instructor's advice
(``info["advice"]``) whenever its last reward was negative (one interaction), 5 runs x 500
steps per instructor; the instructor with the highest mean final cumulative reward is the one
it trusts. Run ``k`` of every learner has the seed of run ``k`` of ``trustlab experiment
--seed S`` (so the sarsa rows are that experiment's sessions) and draws from its seed tree, so
the learners differ only in their rule (``RULES``: the values they choose from, their TD error
and update):

- ``sarsa``: the study's learner, the agent's own (``domain.step.LearnerState``; mu 0.7,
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
from domain.sarsa import LearnerParams
from domain.step import LearnerState, run_seed
from trustlab.envs.visual_recall import study_learner


class QLearning(LearnerState):
    """The study's learner with the off-policy target ``max_a Q(s', a)``."""

    def td_error(self, s: int, a: int, r: int, s2: int, a2: int) -> float:
        return float(r + self.params.gamma * self.q[s2].max() - self.q[s, a])

    def td_error_after(self, td: float, s: int, a: int, r: int, s2: int, a2: int) -> float:
        q_sa = self.q[s, a] + self.params.mu * td  # Q(s, a) once learnt; on a self-loop also in the max
        row = self.q[s2].copy()
        if s2 == s:
            row[a] = q_sa
        return float(r + self.params.gamma * row.max() - q_sa)

    def learn(self, s: int, a: int, r: int, s2: int, a2: int) -> None:
        self.q[s, a] += self.params.mu * self.td_error(s, a, r, s2, a2)


class Bandit(LearnerState):
    """No state at all: a sample-average value per next cell."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.value, self.count = np.zeros(self.n_states), np.zeros(self.n_states)

    def values(self, state: int) -> np.ndarray:
        return self.value

    def td_error(self, s: int, a: int, r: int, s2: int, a2: int) -> float:
        return float(r - self.value[a])

    def td_error_after(self, td: float, s: int, a: int, r: int, s2: int, a2: int) -> float:
        return float(r - (self.value[a] + td / (self.count[a] + 1)))

    def learn(self, s: int, a: int, r: int, s2: int, a2: int) -> None:
        self.count[a] += 1
        self.value[a] += (r - self.value[a]) / self.count[a]


RULES: dict[str, type[LearnerState]] = {"sarsa": LearnerState, "q-learning": QLearning, "bandit": Bandit}
LEARNERS = tuple(RULES)


def run(env: gym.Env, learner: str, seed: int, params: LearnerParams) -> dict:
    """One run seeded ``seed``; returns the final cumulative reward, the interactions and the mean energy.

    Each learner is the agent's own loop on the env (``study_learner``: the same looks, draws and
    asking); only its rule (``RULES``) differs.
    """
    records = study_learner(env, seed, params, learner=RULES[learner])
    return {"final": records[-1].cumulative_reward, "interactions": sum(r.asked for r in records),
            "energy": float(np.mean([r.energy_next for r in records]))}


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
