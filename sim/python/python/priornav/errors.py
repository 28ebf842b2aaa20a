"""The exceptions priornav raises besides ``ValueError`` (bad arguments, actions,
names; the message names the value and lists the valid ones)."""

from __future__ import annotations

import gymnasium as gym


class ResetNeeded(gym.error.ResetNeeded, RuntimeError):
    """``step()`` (or ``render()``) with no running episode: before the first
    ``reset()``, or after the episode terminated or was truncated. Gymnasium's own
    ``ResetNeeded``, so code that catches that catches this."""
