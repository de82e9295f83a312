"""Studies above the simulation: the mechatronic design check over the workspace and along
scenarios (:mod:`.design`), identification of the winch friction and damping from a run's
logs (:mod:`.identify`), and parameter studies (sweeps, Monte Carlo) on dask.distributed or in
process (:mod:`.study`). Figures of all three: :mod:`.figures`.

Layer: above ``sim``, ``batch`` and ``viz``, below ``cli`` (docs/architecture.md).
"""

from __future__ import annotations

from ..errors import InputError

__all__ = ["StudyError"]


class StudyError(InputError):
    """A design check, identification or study request that cannot be used (names the
    field or option)."""
