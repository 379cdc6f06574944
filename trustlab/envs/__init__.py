"""Gymnasium environments of TrustLab; importing this package registers them.

    import gymnasium as gym
    import trustlab.envs  # noqa: F401
    env = gym.make("trustlab/VisualRecall-v0", instructor="reliable", max_steps=500)

Needs the ``gym`` extra (``pip install 'trustlab[gym]'``).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError("trustlab.envs needs gymnasium: pip install 'trustlab[gym]'") from exc

ENV_ID = "trustlab/VisualRecall-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="trustlab.envs.visual_recall:VisualRecallEnv")

__all__ = ["ENV_ID"]
