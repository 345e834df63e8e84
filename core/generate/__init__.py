"""The procedural yarn generator (Algorithms 1 and 2 of the paper, as the authors realise it).

One module per step: :mod:`~core.generate.density` (Eq. 1, Algorithm 2),
:mod:`~core.generate.fibers` (Eqs. 2-3), :mod:`~core.generate.perturb`,
:mod:`~core.generate.flyaways` (loops, hairs of Eq. 11),
:mod:`~core.generate.plying` (Eq. 4), :mod:`~core.generate.stream` (plan and
streaming vertex kernel), on the counter-based draws of
:mod:`~core.generate.random`.
"""

from core.generate.stream import YarnPlan, generate, plan_yarn, vertex_bound, vertex_bounds

__all__ = ["generate", "plan_yarn", "vertex_bound", "vertex_bounds", "YarnPlan", "GENERATOR_VERSION"]

# Bumped whenever the same (params, sample, seed) would give different fibers (ETags depend on it).
GENERATOR_VERSION = "1"
