"""The exceptions and warnings of gearsim.

Every error gearsim raises is a :class:`GearsimError`; bad input is also a :class:`ValueError`
and a run that could not finish a :class:`RuntimeError`, so ordinary ``except`` clauses work.
The message is the one the ``gearsim`` command prints after ``error:`` (the field named, the
value, what is allowed); the parts of it a program may want are attributes.
"""

from __future__ import annotations

from typing import Any, Optional


class GearsimError(Exception):
    """Base class of gearsim's errors.

    ``index`` is the position of the case in ``simulate_many``'s list, else ``None``.
    """

    index: Optional[int] = None

    def __init__(self, message: str, **attrs: Any) -> None:
        super().__init__(message)
        self.message = message
        for k, v in attrs.items():
            setattr(self, k, v)


class ConfigError(GearsimError, ValueError):
    """A model configuration the core rejects.

    ``field`` is the dotted path (``meshes.0.gap_m``; ``None`` when the text does not parse),
    ``value`` the value given, ``allowed`` what is allowed (for a bad reference or override:
    why it does not resolve).
    """

    field: Optional[str] = None
    value: Optional[str] = None
    allowed: Optional[str] = None


class FeatureError(GearsimError, ValueError):
    """Feature or sensor settings the core rejects, or features it cannot compute for a case
    (a steady-state window too short); ``field`` names the setting when one is at fault."""

    field: Optional[str] = None


class SpecError(GearsimError, ValueError):
    """A sweep spec that cannot be used: ``file``, ``line`` and ``col`` (0 when the error has
    no place in the text) and the dotted ``field``."""

    file: str = ""
    line: int = 0
    col: int = 0
    field: Optional[str] = None


class SimulationError(GearsimError, RuntimeError):
    """A simulation that stopped before its end.

    ``kind`` is ``"diverged"`` (the state became non-finite or unphysical: ``time_s``,
    ``step`` and ``location``, the degree of freedom, say where) or ``"stalled"`` (the load is
    above the motor's breakdown torque: ``time_s``).
    """

    kind: str = ""
    time_s: float = float("nan")
    step: Optional[int] = None
    location: Optional[str] = None


class SweepError(GearsimError, RuntimeError):
    """A sweep that could not run: the output folder holds another spec's dataset
    (``kind == "other_spec"``), already holds this shard's cases (``"already_holds"``: pass
    ``resume=True``), is locked by a running sweep (``"locked"``), the cases do not fit in
    memory (``"memory"``), a file could not be written (``"io"``), ..."""

    kind: str = ""


class ArgumentError(GearsimError, ValueError):
    """A bad argument of the Python API itself; ``argument`` names it."""

    argument: str = ""


class ModelWarning(UserWarning):
    """A legal but suspicious model (the warnings ``gearsim simulate`` prints)."""


class SpecWarning(UserWarning):
    """A legal but suspicious sweep spec (the warnings ``gearsim sweep`` prints)."""
