"""Registers stochmotion's OmegaConf resolvers whenever Hydra starts (`stochmotion.resolvers`).

Hydra imports every module below `hydra_plugins` while it builds its config search path, so
conf/ composes with `hydra.compose` as well as under train.py, without importing the training
code first. This module defines no plugin class.
"""

import stochmotion.resolvers  # noqa: F401  (registers on import)
