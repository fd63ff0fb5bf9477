"""One simulated case as Python sees it: the signals as numpy arrays that read the solver's
own buffers (no copy), the features, the steady-state summary and the power ledger."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Mapping, Optional

import numpy as np

from ._native import Config

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


class Signals(Mapping[str, np.ndarray]):
    """Signals sampled on one time base: a mapping of name to float64 array, ordered as the
    model lists them (docs/model.md), with ``t_s`` the sample times and ``units`` per name.

    The arrays are views of the buffers the solver filled (``np.shares_memory`` of two reads
    is true; ``.base`` keeps them alive), writable like any numpy array. Each is made on its
    first read (numpy's view of a buffer costs a few microseconds, paid only for the signals
    used); later reads return the same array.
    """

    def __init__(self, raw: Mapping[str, Any]) -> None:
        self.t_s: np.ndarray = np.asarray(raw["t_s"])
        self._columns: Dict[str, Any] = dict(zip(raw["names"], raw["columns"]))
        self._arrays: Dict[str, np.ndarray] = {}
        self.units: Dict[str, str] = dict(zip(raw["names"], raw["units"]))

    def __getitem__(self, name: str) -> np.ndarray:
        a = self._arrays.get(name)
        if a is None:
            try:
                a = self._arrays[name] = np.asarray(self._columns[name])
            except KeyError:
                raise KeyError(f"no signal `{name}` here; signals are: {', '.join(self._columns)}") from None
        return a

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    @property
    def rate_hz(self) -> float:
        """The sample rate (from the first two sample times; NaN with fewer than two)."""
        return float(1.0 / (self.t_s[1] - self.t_s[0])) if len(self.t_s) > 1 else float("nan")

    def to_frame(self) -> "pd.DataFrame":
        """The signals as a pandas DataFrame indexed by ``t_s`` (a copy; units in ``attrs``)."""
        import pandas as pd

        df = pd.DataFrame({n: self[n] for n in self._columns}, index=pd.Index(self.t_s, name="t_s"))
        df.attrs["units"] = dict(self.units)
        return df

    def __repr__(self) -> str:
        return f"Signals({len(self)} signals x {len(self.t_s)} samples: {', '.join(self._columns)})"


class Case:
    """A finished case: what ``gearsim simulate`` computes, in memory.

    Attributes:
        signals: every solver signal (or those ``signals=`` selected), from t = 0 at the
            output rate: :class:`Signals`.
        t_s: their sample times, seconds (``signals.t_s``).
        record: what the sensor chain recorded (the featurised signals and tachometers at the
            sensor rate, its noise and ADC): the numbers the features saw.
        features: feature values by column name (``<signal>__<feature>``, the columns of a
            sweep row; NaN where a feature is undefined), ordered; ``feature_units`` their units.
        summary: mean, RMS, minimum and maximum of every signal over the steady window
            ``[steady_start_s, t_end_s]`` (``gearsim simulate --json``'s ``signals``).
        power: the power ledger over the steady window (input, output, stored, dissipated by
            kind, residual, watts; ``efficiency``), ``None`` if the integrator keeps none.
        solver: the integrator's counters; ``steps``, ``samples``, ``wall_s`` and
            ``steps_per_s`` of the solver's time loop; ``case_wall_s`` the whole case's in
            Rust (validation, simulation, features: what a call adds is the rest).
        warnings: the model's and the run's warnings, as the CLI prints them.
        config: the resolved configuration (rerun it with ``gearsim.simulate(config=...)``).
    """

    def __init__(self, raw: Mapping[str, Any]) -> None:
        self.signals = Signals(raw["signals"])
        self.record = Signals(raw["record"])
        self.features: Dict[str, float] = dict(zip(raw["feature_names"], raw["feature_values"]))
        self.feature_units: Dict[str, str] = dict(zip(raw["feature_names"], raw["feature_units"]))
        self.summary: Dict[str, Dict[str, float]] = raw["summary"]
        self.power: Optional[Dict[str, Any]] = raw["power"]
        self.solver: Dict[str, Any] = raw["solver"]
        self.steps: int = raw["steps"]
        self.samples: int = raw["samples"]
        self.wall_s: float = raw["wall_s"]
        self.steps_per_s: float = raw["steps_per_s"]
        self.case_wall_s: float = raw["case_wall_s"]
        self.steady_start_s: float = raw["steady_start_s"]
        self.t_end_s: float = raw["t_end_s"]
        self.warnings: List[str] = [w[3] for w in raw["warnings"]]
        self.warning_codes: List[str] = [w[0] for w in raw["warnings"]]
        self.config: Config = raw["config"]

    @property
    def t_s(self) -> np.ndarray:
        """Sample times of ``signals``, seconds."""
        return self.signals.t_s

    def features_row(self, name: Optional[str] = None) -> "pd.Series":
        """The features as one pandas row (a Series named ``name``; units in ``attrs``):
        ``pd.DataFrame([c.features_row() for c in cases])`` is a feature table."""
        import pandas as pd

        row = pd.Series(self.features, name=name, dtype="float64")
        row.attrs["units"] = dict(self.feature_units)
        return row

    def __repr__(self) -> str:
        return (
            f"Case(t_end_s={self.t_end_s}, {len(self.signals)} signals x {self.samples} samples, "
            f"{len(self.features)} features, {self.steps} steps in {self.wall_s:.3f} s)"
        )
