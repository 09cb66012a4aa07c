"""One shape check for the numeric core (as kornia's ``KORNIA_CHECK_SHAPE``): arrays against a spec.

A spec names each axis: a number (that size), a letter or word (a size bound on first use and the same
wherever the name appears again in one :class:`Shapes`), or ``*`` (any). A mismatch is a ``ValueError``
naming the array, the spec with the sizes bound so far, and the shape found: these are programming
errors of a caller, not bad input files (those are :class:`~celproxy.errors.InputError`, raised in io/).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Shapes", "check_shape"]


class Shapes:
    """Axis sizes bound by name across several checks.

    >>> s = Shapes()
    >>> s.check("drawn", np.zeros((4, 3, 2)), "F, M, 2")
    >>> s.check("prior", np.zeros((4, 3, 3)), "F, M, 3")
    >>> s["F"], s["M"]
    (4, 3)
    >>> s.check("prior", np.zeros((5, 3, 3)), "F, M, 3")
    Traceback (most recent call last):
    ...
    ValueError: prior must be (F=4, M=3, 3); got (5, 3, 3)
    """

    def __init__(self, **known: int) -> None:
        self.sizes: dict[str, int] = dict(known)

    def __getitem__(self, name: str) -> int:
        return self.sizes[name]

    def check(self, name: str, array, spec: str) -> None:
        shape = np.shape(array)
        axes = [a.strip() for a in spec.split(",")]

        def show() -> str:
            parts = [f"{a}={self.sizes[a]}" if a in self.sizes else a for a in axes]
            return f"({', '.join(parts)})"

        if len(shape) != len(axes):
            raise ValueError(f"{name} must be {show()}; got {shape}")
        bound: dict[str, int] = {}
        for a, n in zip(axes, shape):
            if a == "*":
                continue
            if a.isdigit():
                if n != int(a):
                    raise ValueError(f"{name} must be {show()}; got {shape}")
                continue
            want = self.sizes.get(a, bound.get(a))
            if want is not None and want != n:
                raise ValueError(f"{name} must be {show()}; got {shape}")
            bound[a] = n
        self.sizes.update(bound)


def check_shape(name: str, array, spec: str, **known: int) -> dict[str, int]:
    """Check one array against ``spec`` (sizes ``known`` by name); returns the sizes bound.

    >>> check_shape("points", np.zeros((7, 2)), "N, 2")
    {'N': 7}
    """
    s = Shapes(**known)
    s.check(name, array, spec)
    return s.sizes
