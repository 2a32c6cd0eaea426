"""The state of every part of a trial, and the kernel contract of fesmj's built-in parts.

Two kinds of parts keep state:

* **Kernel parts** (every built-in stage, stimulator, measurement and controller) hold their
  parameters in ``p`` and their state in ``s``, flat lists of floats with a documented layout, and
  are advanced by a *kernel*: a module-level function ``kernel(p, s, *inputs) -> outputs`` that
  reads only its arguments, writes only ``s`` (state at step k on entry, at step k + 1 on return)
  and its return value or the output lists it is given. Kernels use nothing but float arithmetic,
  ``math`` and indexing, so the same function runs on Python lists in the Python loop and on float64
  arrays in a compiled or batched loop. Lists, not numpy arrays, back the state in the Python loop
  because reading and writing a list element costs about 30 ns against 170 ns for a numpy element
  (measured on these machines). ``params`` and ``state`` expose them as float64 arrays;
  ``set_state`` writes an array back bit for bit (float64 round-trips exactly).
* **Custom parts** (a user's own stage or controller) keep state in plain attributes; the
  :class:`Stateful` mixin saves and restores them by deep copy.

Both give ``get_state()`` / ``set_state(state)`` so that a snapshot restores a trial exactly.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np


class Stateful:
    """Mixin giving exact ``get_state`` / ``set_state`` for objects that keep state in attributes.

    Attributes named in ``_handles`` (views of MuJoCo arrays or cached bound methods set by
    ``bind``) are skipped; nested ``Stateful`` attributes are saved and restored in place (so
    outside references stay valid); everything else is deep-copied.
    """

    _handles: tuple[str, ...] = ()

    def get_state(self) -> dict[str, Any]:
        return {
            k: v.get_state() if isinstance(v, Stateful) else copy.deepcopy(v)
            for k, v in self.__dict__.items()
            if k not in self._handles and k != "_fesmj_owner"
        }

    def set_state(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            current = self.__dict__.get(k)
            if isinstance(current, Stateful):
                current.set_state(v)
            else:
                self.__dict__[k] = copy.deepcopy(v)


class Kernel:
    """Mixin of the built-in parts: parameters ``p`` and state ``s`` as flat float lists.

    A subclass documents the layout of ``p`` and ``s`` (``param_names`` / ``state_names`` where
    they have a fixed length) and sets ``kernel`` to its step function. The lists are created
    once and only ever changed in place, so a loop may hold references to them.
    """

    param_names: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()
    p: list[float]
    s: list[float]

    @property
    def params(self) -> np.ndarray:
        """The parameters as a float64 array (a copy)."""
        return np.array(self.p, dtype=np.float64)

    @property
    def state(self) -> np.ndarray:
        """The state as a float64 array (a copy)."""
        return np.array(self.s, dtype=np.float64)

    def get_state(self) -> np.ndarray:
        return self.state

    def set_state(self, state) -> None:
        values = np.asarray(state, dtype=np.float64)
        if values.shape != (len(self.s),):
            from fesmj.errors import ParameterError

            raise ParameterError(
                f"{type(self).__name__} state",
                f"shape {values.shape}",
                f"a flat array of {len(self.s)} values (this part's state)",
            )
        self.s[:] = values.tolist()


def part_state(part: Any) -> Any:
    """The state of a part for a snapshot: a kernel's array, a stateful part's dict, or None."""
    get = getattr(part, "get_state", None)
    return get() if get is not None else None


def restore_part(part: Any, state: Any) -> None:
    if state is not None:
        part.set_state(state)


def defined_at(obj: Any, attr: str) -> int:
    """The position in ``type(obj)``'s MRO of the class that defines ``attr`` (lower: more specific;
    the MRO's length when no class does)."""
    mro = type(obj).__mro__
    return next((i for i, c in enumerate(mro) if attr in vars(c)), len(mro))


def provides_kernel(obj: Any, method: str, kernel: str = "kernel") -> bool:
    """Whether ``obj`` runs by its kernel: its class gives ``kernel`` (a callable class attribute,
    e.g. a ``staticmethod`` of a module-level function) at least as specifically as ``method``, the
    method the Python loop would call otherwise. A subclass that overrides ``method`` without a
    kernel of its own runs by its method; any class may provide one, a user's as well as fesmj's."""
    if not callable(getattr(type(obj), kernel, None)):
        return False
    return defined_at(obj, kernel) <= defined_at(obj, method)
