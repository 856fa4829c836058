"""The LANRO simulation: a PyBullet Panda, coloured objects and synthetic instructions.

Importing this package registers the paper's environment ids with gymnasium.
"""

from lanro.env.core import LanroEnv
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.env.registration import ENV_IDS, register_envs

register_envs()

__all__ = ["ENV_IDS", "Language", "LanroEnv", "Mode", "ObservationLayout", "register_envs"]
