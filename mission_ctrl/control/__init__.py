"""Flying a team through the search over MAVLink.

- :mod:`.team`: from the ground to the start cells (streams, GUIDED, arming, takeoff),
  and home at the end;
- :mod:`.loop`: the search loop, scans and losses into the session, waypoints out, with
  its two schedulers (strict lockstep and free-running).
"""

from .loop import FreeScheduler, SearchController, StepReport, StrictScheduler
from .team import ControlConfig, goto_cells, prepare_team, return_team

__all__ = ["ControlConfig", "FreeScheduler", "SearchController", "StepReport",
           "StrictScheduler", "goto_cells", "prepare_team", "return_team"]
