"""The search strategies, one class each, in one registry.

=============  ===========  ==================  =================================================
name           kind         parameters          what it decides
=============  ===========  ==================  =================================================
random         random       StrategyParams      a uniformly random viable move
greedy         lookahead    PlannerParams       eq. 14 (pins T = 1, w_c = 0)
cooperative    lookahead    PlannerParams       eqs. 21-27: T-step look-ahead, rivaling force
coordinated    coordinated  CoordinatedParams   survival for good, intentions shared in turn
=============  ===========  ==================  =================================================

A strategy is named by a spec string (``cooperative:T=2:w_c=0``, :mod:`.spec`) and
decides through :func:`~mission_ctrl.search.planner.decide`, which finds its rule from
its parameters' ``kind``. Ties are broken uniformly at random with caller-supplied keys
(:func:`.base.choose`), so the same keys give the same decisions whatever transport
carries them.

A new strategy is one module of this package: a subclass of :class:`Strategy` (its
``name``, ``kind``, ``description``, a ``Params`` dataclass derived from
:class:`StrategyParams` if it has keys of its own, and :meth:`Strategy.moves`) decorated
with :func:`register_strategy`. Every module here is imported with the package (the
paper's strategies first, in the order above, then the others by module name), so every
runner, the experiment and the CLI know it by its name. A strategy defined elsewhere (a
test's) is known once its module has registered it.
"""

import importlib
import pkgutil

from .base import (STRATEGIES, TIE_TOLERANCE, Strategy, StrategyParams, choose, of_vehicles,
                   register_strategy, rule_for, strategy_names, unregister_strategy)
from .lookahead import MAX_T, LookAhead, PlannerParams, decision_values
from .random import Random
from .greedy import Greedy
from .cooperative import Cooperative
from .coordinated import Coordinated, CoordinatedParams
from .spec import StrategySpec, read_spec, strategy_named

__all__ = [
    "Cooperative", "Coordinated", "CoordinatedParams", "Greedy", "LookAhead", "MAX_T",
    "PlannerParams", "Random", "STRATEGIES", "Strategy", "StrategyParams", "StrategySpec",
    "TIE_TOLERANCE", "choose", "decision_values", "of_vehicles", "read_spec",
    "register_strategy", "rule_for", "strategy_named", "strategy_names", "unregister_strategy",
]


def _import_every_module() -> None:
    """Import this package's other modules: a strategy added as one file registers itself."""
    for name in sorted(m.name for m in pkgutil.iter_modules(__path__)):
        importlib.import_module(f"{__name__}.{name}")


_import_every_module()
