"""When a class's fast path may stand in for the methods it mirrors.

Several classes have a fast version of some methods, giving their numbers bit for bit: a
trajectory's one-time :meth:`~dlcc_pin.trajectory.Trajectory._evaluate_one` mirrors its
``_evaluate``, a time law's ``_law1`` its ``_law``, a constraint's stacked ``targets_at``,
``residuals_and_jacobians``, ``drifts`` and ``velocity_target`` its one-sample ``target``,
``residual``, ``jacobian`` and ``drift``. A subclass that overrides a mirrored method but not the
fast one (a user's ``StraightLine`` with another ``_evaluate``) must not get the parent's fast
path, which would give the parent's numbers: :func:`fast_path_holds` says whether the fast
method is defined at or below every method it mirrors, and the callers fall back to the base
class's generic version (built on the mirrored methods) when it is not.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache


def _definer(cls: type, name: str) -> type:
    """The class of ``cls``'s method resolution order that defines ``name``."""
    return next(k for k in cls.__mro__ if name in k.__dict__)


@cache
def fast_path_holds(cls: type, fast: str, mirrors: Sequence[str], base: type) -> bool:
    """Whether ``cls``'s ``fast`` method gives the numbers of its ``mirrors`` methods: it is
    ``base``'s generic version (written on the mirrored methods), or the class defining it
    defines or inherits every mirrored method as ``cls`` has it. ``mirrors``: a tuple."""
    where = _definer(cls, fast)
    return where is base or all(issubclass(where, _definer(cls, m)) for m in mirrors)


__all__ = ["fast_path_holds"]
