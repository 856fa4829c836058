"""LANRO toolkit: language-conditioned Panda environment, datasets and hindsight-instruction relabelling.

Importing the package registers the paper's environment ids with gymnasium (as panda-gym and
lanro-gym do), so ``gym.make("PandaNLReach2ColorShape-v0")`` works after ``import lanro`` and
``gym.make("lanro:PandaNLReach2ColorShape-v0")`` works without it. Registration needs only gymnasium;
PyBullet loads when an environment is made.
"""

from lanro.stopping import signals_deferred
from lanro.version import __version__

# Ctrl-C is held back while gymnasium (and numpy) load: an interrupt inside numpy's C initialisation
# would leave it half-initialised. It arrives as this import ends; the console scripts (lanro_entry)
# import the package inside their guard, so there it is one line, never a traceback
with signals_deferred():
    from lanro.env.registration import register_envs

    register_envs()

__all__ = ["__version__"]
