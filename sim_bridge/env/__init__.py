"""The search as PettingZoo and Gymnasium environments, for reinforcement learning.

    from sim_bridge import env as search_env
    par = search_env.parallel_env(N=3, T_f=100)        # PettingZoo ParallelEnv
    aec = search_env.env(comm_range=4)                   # its AEC form
    gym = search_env.gym_env(reward="targets")           # one agent commands the team
    gym = gymnasium.make("coopsearch/Search-v0", N=3)    # the same, registered
    batch = search_env.BatchEnv(n_envs=256)              # many episodes in one numpy step
    policy = search_env.Baseline("cooperative")          # the planner, acting through them

Keys are a ``preset`` (default ``paper``) or a ``scenario``, any scenario key (as
``--set``), and the env options ``reward``, ``window``, ``render_mode`` and
``invalid_action``. Needs ``pip install 'coopsearch[env]'`` (PettingZoo, Gymnasium).
"""

from ._deps import require

require()

from .baselines import BASELINES, Baseline  # noqa: E402
from .batch import BatchEnv  # noqa: E402
from .observe import CHANNELS, PADDING, POSE  # noqa: E402
from .options import OPTION_KEYS, REWARDS, EnvOptions  # noqa: E402
from .parallel import SearchParallelEnv, env, parallel_env  # noqa: E402
from .team import GYM_ID, TeamEnv, gym_env, register  # noqa: E402

register()

__all__ = ["BASELINES", "CHANNELS", "GYM_ID", "OPTION_KEYS", "PADDING", "POSE", "REWARDS",
           "Baseline", "BatchEnv", "EnvOptions", "SearchParallelEnv", "TeamEnv", "env",
           "gym_env", "parallel_env"]
