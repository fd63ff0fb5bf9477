"""gearsim from Python: simulate a gearbox with damaged teeth, run sweeps into Parquet datasets
and load them for machine learning, in process (the compiled engine of the ``gearsim``
command; docs/python.md).

>>> import gearsim
>>> case = gearsim.simulate(preset="rig", t_end=0.5, set={"defects.0.size": 0.5})
>>> case.signals["housing_accel_top"]          # numpy float64, the solver's own buffer
>>> case.features["housing_accel_top__rms"]    # the features a sweep row has
>>> gearsim.sweep("sweeps/smoke.toml", out="results/smoke")
>>> ds = gearsim.open("results/smoke")         # cases, labels, splits, windows, torch, HF

Results equal the CLI's to the bit: ``simulate`` is ``gearsim simulate``, ``sweep`` is
``gearsim sweep``. Errors are :class:`GearsimError` subclasses carrying the CLI's messages.
"""

from __future__ import annotations

import os
import sys
import time
import warnings as _warnings
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

try:
    from . import _native
except ImportError as e:  # pragma: no cover - depends on how the package was found
    raise ImportError(
        "gearsim's compiled part (gearsim._native) is missing: install the package with "
        "`pip install ./python` from the repository (a Python started inside the python/ "
        f"folder imports the sources instead of the installed package): {e}"
    ) from e

from ._case import Case, Signals
from ._dataset import Dataset, Windows, open
from ._errors import (
    ArgumentError,
    ConfigError,
    FeatureError,
    GearsimError,
    ModelWarning,
    SimulationError,
    SpecError,
    SpecWarning,
    SweepError,
)
from ._native import Config, Spec

__version__: str = _native.__version__
#: Names of the built-in models.
PRESETS: List[str] = list(_native.PRESETS)

__all__ = [
    "ArgumentError",
    "Case",
    "Config",
    "ConfigError",
    "Dataset",
    "FeatureError",
    "GearsimError",
    "ModelWarning",
    "PRESETS",
    "SimulationError",
    "Signals",
    "Spec",
    "SpecError",
    "SpecWarning",
    "SweepError",
    "SweepSummary",
    "Windows",
    "default_threads",
    "dry_run",
    "load_spec",
    "open",
    "preset",
    "simulate",
    "simulate_many",
    "sweep",
]

PathLike = Union[str, "os.PathLike[str]"]
#: A model: a :class:`Config`, a model file (TOML, or JSON by its ``.json`` name) or a dict.
ConfigLike = Union[Config, PathLike, Mapping[str, Any]]
#: ``[sensor]`` or ``[features]`` settings: TOML text or a dict (docs/sweeps.md).
Settings = Union[str, Mapping[str, Any]]


def preset(name: str = "paper") -> Config:
    """A built-in model (``"paper"``: the paper's gearbox; ``"rig"``: the same box made
    physically consistent for diagnostics, with housing accelerometers and a tachometer;
    ``"phm2009"``: the rig's physics in the PHM 2009 challenge gearbox's layout)."""
    return _native.preset(name)


def default_threads() -> int:
    """Worker threads when none are given: ``SLURM_CPUS_PER_TASK``, else the CPUs this
    process may run on (as the ``gearsim`` command)."""
    slurm = os.environ.get("SLURM_CPUS_PER_TASK", "").strip()
    if slurm.isdigit() and int(slurm) > 0:
        return int(slurm)
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _config(config: Optional[ConfigLike], preset_name: str) -> Config:
    """The base model: ``config`` (a Config is copied, never changed), else the preset."""
    if config is None:
        return _native.preset(preset_name)
    if isinstance(config, Config):
        return config.copy()
    if isinstance(config, Mapping):
        return Config.from_dict(config)
    return Config.from_file(config)


def _resolve(
    config: Optional[ConfigLike],
    preset_name: str,
    set: Optional[Mapping[str, Any]],
    t_end: Optional[float],
) -> Config:
    """The case's model as ``gearsim simulate --config/--preset --set ... --t-end`` builds it:
    the overrides in order, then ``t_end`` (which moves the steady window's start to
    ``t_end / 2`` when the base model's start is not before it)."""
    cfg = _config(config, preset_name)
    items = list((set or {}).items())
    if t_end is not None:
        items.append(("sim.t_end_s", t_end))
        if cfg.get("sim.steady_start_s") >= t_end:
            items.append(("sim.steady_start_s", t_end / 2.0))
    if items:
        cfg.update(items)
    return cfg


def _warn(case: Case, stacklevel: int) -> None:
    for w in case.warnings:
        _warnings.warn(w, ModelWarning, stacklevel=stacklevel + 1)


def simulate(
    preset: str = "paper",
    config: Optional[ConfigLike] = None,
    set: Optional[Mapping[str, Any]] = None,
    t_end: Optional[float] = None,
    signals: Optional[Sequence[str]] = None,
    sensor: Optional[Settings] = None,
    features: Optional[Settings] = None,
    seed: int = 0,
    warn: bool = True,
) -> Case:
    """Simulates one case, as ``gearsim simulate`` does, with the GIL released.

    Args:
        preset: the built-in model used when no ``config`` is given (``gearsim.PRESETS``).
        config: the model: a :class:`Config`, a model file or a dict.
        set: dotted-path overrides, ``{"defects.0.size": 0.5, "meshes.0.gap_m": 50e-6}``,
            applied in order as ``--set`` does.
        t_end: simulated seconds (``--t-end``).
        signals: the signals to return (names or ``*`` patterns; default all). The summary
            covers every signal whatever this selects.
        sensor: the ``[sensor]`` chain (``--sensor``), default the solver output as it is.
        features: the ``[features]`` settings (``--features``), default built-in.
        seed: the seed of the sensor noise (``--seed``).
        warn: issue the model's warnings as :class:`ModelWarning` (they are also in
            ``Case.warnings``).

    Raises:
        ConfigError: a value the model does not accept (``field`` names it).
        FeatureError: bad sensor or feature settings.
        SimulationError: the run diverged or the motor stalled.
        KeyboardInterrupt: Ctrl-C (the run stops within a sample).
    """
    cfg = _resolve(config, preset, set, t_end)
    raw = _native.simulate(
        cfg,
        sensor=sensor,
        features=features,
        seed=seed,
        signals=list(signals) if signals is not None else None,
    )
    case = Case(raw)
    if warn:
        _warn(case, stacklevel=2)
    return case


def simulate_many(
    configs: Iterable[ConfigLike],
    threads: Optional[int] = None,
    signals: Optional[Sequence[str]] = None,
    sensor: Optional[Settings] = None,
    features: Optional[Settings] = None,
    seed: Union[int, Sequence[int]] = 0,
    errors: str = "raise",
    progress: Union[bool, Callable[[int, int], Any]] = False,
    warn: bool = True,
) -> List[Union[Case, GearsimError]]:
    """Simulates many cases on a pool of ``threads`` workers (default
    :func:`default_threads`), with the GIL released; each is the case :func:`simulate`
    runs, to the bit, whatever the thread count.

    Args:
        configs: the models (each a :class:`Config`, a model file or a dict).
        seed: one sensor-noise seed for all, or one per config.
        errors: ``"raise"``: raise the first failed case's error (its ``index`` set) once all
            have run; ``"return"``: put each failed case's exception in its place.
        progress: a tqdm bar (``True``, when tqdm is installed) or ``callable(done, total)``.

    Other arguments are :func:`simulate`'s. Returns the cases in the order of ``configs``.
    """
    cfgs = [_config(c, "paper") for c in configs]
    seeds = [seed] * len(cfgs) if isinstance(seed, int) else [int(s) for s in seed]
    bar = None
    callback: Optional[Callable[[int, int], Any]] = None
    if callable(progress):
        callback = progress
    elif progress:
        bar = _tqdm(total=len(cfgs), unit="case")
        if bar is not None:
            callback = lambda done, total: bar.update(1)  # noqa: E731
    try:
        raws = _native.simulate_many(
            cfgs,
            threads=threads if threads is not None else default_threads(),
            sensor=sensor,
            features=features,
            seeds=seeds,
            signals=list(signals) if signals is not None else None,
            errors=errors,
            progress=callback,
        )
    finally:
        if bar is not None:
            bar.close()
    out: List[Union[Case, GearsimError]] = [
        r if isinstance(r, BaseException) else Case(r) for r in raws
    ]
    if warn:
        seen = set()
        for c in out:
            if isinstance(c, Case):
                for w in c.warnings:
                    if w not in seen:
                        seen.add(w)
                        _warnings.warn(w, ModelWarning, stacklevel=2)
    return out


SpecLike = Union[Spec, PathLike]


def load_spec(spec: SpecLike, dir: Optional[PathLike] = None) -> Spec:
    """A sweep spec, validated (every case checked): a :class:`Spec`, a spec file, or spec
    text (a string with a newline or ``=``; model paths relative to ``dir``, default the
    current folder)."""
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, str) and ("\n" in spec or "=" in spec):
        return Spec.parse(spec, file="<spec>", dir=None if dir is None else Path(dir))
    return Spec.load(Path(spec))


class SweepSummary:
    """What a run did (the CLI's closing lines): ``selected`` cases of the shard, ``skipped``
    (already in the dataset), ``ran`` now with ``simulations`` simulations, ``counts`` by
    status, ``not_ok`` cases of the shard whose status is not ``ok``, ``interrupted``,
    ``wall_s``, ``threads``, ``notes`` (what recovery found), and ``out``, the dataset."""

    def __init__(self, raw: Mapping[str, Any]) -> None:
        self.out: Path = Path(raw["out"])
        self.selected: int = raw["selected"]
        self.skipped: int = raw["skipped"]
        self.ran: int = raw["ran"]
        self.simulations: int = raw["simulations"]
        self.counts: Dict[str, int] = dict(raw["counts"])
        self.not_ok: int = raw["not_ok"]
        self.interrupted: bool = raw["interrupted"]
        self.wall_s: float = raw["wall_s"]
        self.writer_s: float = raw["writer_s"]
        self.threads: int = raw["threads"]
        self.parts_written: int = raw["parts_written"]
        self.notes: List[str] = list(raw["notes"])

    def open(self) -> Dataset:
        """The dataset written."""
        return open(self.out)

    def __repr__(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.counts.items()) or "nothing run"
        return (
            f"SweepSummary(ran {self.ran} cases ({counts}) in {self.wall_s:.2f} s on "
            f"{self.threads} threads; {self.skipped} already done; not ok {self.not_ok}; {self.out})"
        )


def _tqdm(**kwargs: Any) -> Any:
    """A notebook-aware tqdm bar, or ``None`` without tqdm."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(**kwargs)


class _Log:
    """Progress as the CLI logs it without a terminal: a line to stderr every 10 s."""

    def __init__(self) -> None:
        self.todo = self.done = self.not_ok = 0
        self.started = self.last = time.monotonic()

    def line(self) -> None:
        t = time.monotonic() - self.started
        print(
            f"sweep: {self.done}/{self.todo} cases, {self.done / max(t, 1e-9):.2f} cases/s, "
            f"elapsed {t:.1f}s, {self.not_ok} not ok",
            file=sys.stderr,
        )


def _progress(progress: Union[None, bool, Callable[[Dict[str, Any]], Any]]) -> Any:
    """The native progress callback for ``sweep``'s ``progress`` argument, and a closer."""
    if progress is False:
        return None, lambda: None
    if callable(progress):
        return progress, lambda: None
    state: Dict[str, Any] = {"bar": None}
    log = _Log()

    def on_event(e: Dict[str, Any]) -> None:
        if e["event"] == "start":
            state["bar"] = _tqdm(total=e["todo"], unit="case", desc="sweep")
            log.todo = e["todo"]
            return
        bar = state["bar"]
        if e["status"] != "ok":
            log.not_ok += 1
            if bar is not None:
                bar.set_postfix_str(f"{log.not_ok} not ok")
        log.done += 1
        if bar is not None:
            bar.update(1)
        elif time.monotonic() - log.last >= 10.0:
            log.last = time.monotonic()
            log.line()

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    return on_event, close


def sweep(
    spec: SpecLike,
    out: PathLike,
    threads: Optional[int] = None,
    resume: bool = True,
    retry_failed: bool = False,
    shard: Optional[str] = None,
    progress: Union[None, bool, Callable[[Dict[str, Any]], Any]] = None,
    allow_warnings: Sequence[str] = (),
    break_lock: bool = False,
) -> SweepSummary:
    """Runs a sweep into the dataset folder ``out``: the dataset ``gearsim sweep SPEC --out
    DIR`` writes, cell for cell, with the GIL released.

    Args:
        spec: a :class:`Spec`, a spec file, or spec text (:func:`load_spec`).
        out: the dataset folder (created; shards of one sweep share it).
        threads: worker threads (default :func:`default_threads`).
        resume: run only the cases the folder does not hold yet (``--resume``); with
            ``False`` a folder that holds some of them is a :class:`SweepError`.
        retry_failed: also rerun cases whose status is not ``ok`` (``--retry-failed``).
        shard: ``"I/N"``, the cases with ``case_index % N == I`` (default all).
        progress: ``None``: a tqdm bar when tqdm is installed (notebook-aware), else a log
            line every 10 s; ``False``: nothing; a callable: called with each event dict
            (``{"event": "start", "todo", "selected"}``, then ``{"event": "case", "index",
            "status", "wall_s", "error"}``).
        allow_warnings: warning codes not to issue (``--allow-warning``).
        break_lock: take over the shard's lock even if its holder looks alive.

    Cases that fail, diverge or stall are rows with their status, not exceptions: see
    ``SweepSummary.not_ok``. Ctrl-C stops the run cleanly (the finished cases are saved; run
    again to do the rest) and raises ``KeyboardInterrupt``.
    """
    s = load_spec(spec)
    for code, message in s.warnings(list(allow_warnings)):
        _warnings.warn(
            f"[{code}] {message} (silence with allow_warnings=[{code!r}] or [run] allow_warnings)",
            SpecWarning,
            stacklevel=2,
        )
    callback, close = _progress(progress)
    try:
        raw = _native.run_sweep(
            s,
            Path(out),
            threads=threads if threads is not None else default_threads(),
            shard=shard,
            resume=resume,
            retry_failed=retry_failed,
            break_lock=break_lock,
            progress=callback,
        )
    finally:
        close()
    return SweepSummary(raw)


def dry_run(
    spec: SpecLike, threads: Optional[int] = None, shard: Optional[str] = None
) -> Dict[str, Any]:
    """What ``gearsim sweep SPEC --dry-run`` reports, as a dict (``total`` and ``selected``
    cases, the ``first`` cases ``(index, id, description)``, ``steps_per_s`` of a calibration
    run, ``estimate_s`` on ``threads`` workers, the memory check). Writes nothing."""
    return _native.dry_run(
        load_spec(spec),
        threads=threads if threads is not None else default_threads(),
        shard=shard,
    )
