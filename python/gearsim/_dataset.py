"""A sweep dataset read back (docs/dataset.md): the cases with pyarrow or pandas, their labels
and splits, the features as a matrix, the waveform windows as an ``(N, C, L)`` float32 array,
a PyTorch ``Dataset`` over them and the Hugging Face view. Needs pyarrow (and pandas, torch,
``datasets`` for the views that return theirs), no compiled code."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa

#: The typed label columns of every case row.
LABELS: Tuple[str, ...] = ("healthy", "fault_kind", "fault_gear", "fault_tooth", "fault_severity")
#: The splits of the ``split`` column.
SPLITS: Tuple[str, ...] = ("train", "val", "test")
#: The Hugging Face names of :data:`SPLITS`, as ``load_dataset(DIR)`` gives them.
HF_SPLITS: Tuple[str, ...] = ("train", "validation", "test")


def _pq() -> Any:
    try:
        import pyarrow.parquet as pq
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("gearsim.open needs pyarrow: pip install pyarrow") from e
    return pq


def _check_split(split: Optional[str]) -> None:
    if split is not None and split not in SPLITS:
        from ._errors import ArgumentError

        raise ArgumentError(
            f"`split`: `{split}`: one of {', '.join(SPLITS)} (or None for all)", argument="split"
        )


class Windows:
    """Waveform windows as arrays: ``x`` is ``(N, C, L)`` float32 (N windows, or cases when the
    spec cuts no windows; C signals in ``signals`` order; L samples at ``rate_hz``), ``index``
    a pandas DataFrame of the same N rows (``case_index``, ``window_index``, ``t_start_s``,
    ``split``, the axes and the label columns)."""

    def __init__(self, x: np.ndarray, index: "pd.DataFrame", signals: List[str], rate_hz: float):
        self.x = x
        self.index = index
        self.signals = signals
        self.rate_hz = rate_hz

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def labels(self, column: str, classes: Optional[Sequence[Any]] = None) -> Tuple[np.ndarray, List[Any]]:
        """``column`` of every window as class codes (int64 indices into ``classes``,
        default its sorted distinct values here) and the classes."""
        values = [None if _missing(v) else v for v in self.index[column].tolist()]
        cls = sorted(set(values), key=_sort_key) if classes is None else list(classes)
        pos = {v: i for i, v in enumerate(cls)}
        missing = [v for v in set(values) if v not in pos]
        if missing:
            from ._errors import ArgumentError

            raise ArgumentError(f"`classes`: {missing} not among {cls}", argument="classes")
        return np.array([pos[v] for v in values], dtype=np.int64), cls

    def __repr__(self) -> str:
        n, c, length = self.x.shape
        return f"Windows({n} x {c} signals ({', '.join(self.signals)}) x {length} samples at {self.rate_hz:g} Hz)"


def _missing(v: Any) -> bool:
    """A null cell as pandas gives it: ``None``, NaN or ``pd.NA``."""
    return v is None or (isinstance(v, float) and v != v) or type(v).__name__ == "NAType"


def _sort_key(v: Any) -> Tuple[int, Any]:
    """Orders class values with ``None`` (healthy cases' fault columns) first."""
    return (0, "") if v is None else (1, v)


class Dataset:
    """A gearsim sweep dataset, ``gearsim.open(DIR)``: ``DIR`` holds the case rows (every
    Parquet file in it), ``DIR.waveforms`` the waveforms of a spec with ``[waveforms]``.

    Attributes:
        path, waveforms_path: the two folders; baseline_path the baseline view's file.
        spec: the canonical spec (``_spec.json``); ``name``, ``spec_hash``, ``axes``.
        feature_columns: the ``<signal>__<feature>`` columns (not the ``quality__`` ones).
    """

    def __init__(self, path: Union[str, "os.PathLike[str]"]) -> None:
        self.path = Path(path)
        spec_file = self.path / "_spec.json"
        if not spec_file.is_file():
            from ._errors import SweepError

            raise SweepError(
                f"{self.path} is not a gearsim dataset (no _spec.json)", kind="not_a_dataset"
            )
        stored = json.loads(spec_file.read_text())
        self.spec: Dict[str, Any] = stored["spec"]
        self.spec_hash: str = stored["spec_hash"]
        self.name: str = self.spec["name"]
        self.axes: List[str] = [a["name"] for a in self.spec["axes"]]
        self.waveforms_path = Path(os.path.normpath(self.path) + ".waveforms")
        self.baseline_path = Path(os.path.normpath(self.path) + ".baseline") / "cases.parquet"
        self._cases: Optional["pa.Table"] = None

    @property
    def manifest(self) -> Optional[Dict[str, Any]]:
        """``_manifest.json`` (shards, files, digests, timings), or ``None`` before any run
        has finished."""
        m = self.path / "_manifest.json"
        return json.loads(m.read_text()) if m.is_file() else None

    @property
    def cases(self) -> "pa.Table":
        """Every case row as a pyarrow Table, in ``case_index`` order (read once)."""
        if self._cases is None:
            self._cases = _pq().read_table(self.path).sort_by("case_index")
        return self._cases

    @property
    def baseline_cases(self) -> "pa.Table":
        """The baseline view (``DIR.baseline/cases.parquet``, a spec with ``[baseline]`` once
        every case has its row): every case row with ``baseline_records``, NA4*, FM4* and a
        ``_base_z`` per measured feature against its unit's healthy history, in
        ``case_index`` order (docs/sweeps.md)."""
        if not self.baseline_path.is_file():
            from ._errors import SweepError

            why = (
                "its spec has no [baseline] table"
                if "baseline" not in self.spec
                else "not every case has its row yet (finish or merge the dataset)"
            )
            raise SweepError(f"{self.path} has no baseline view: {why}", kind="no_baseline")
        return _pq().read_table(self.baseline_path).sort_by("case_index")

    def __len__(self) -> int:
        return int(self.cases.num_rows)

    @property
    def feature_columns(self) -> List[str]:
        return [c for c in self.cases.schema.names if "__" in c and not c.startswith("quality__")]

    def to_pandas(self, ok_only: bool = False) -> "pd.DataFrame":
        """The cases as a pandas DataFrame (``ok_only``: the ``status == "ok"`` rows)."""
        df = self.cases.to_pandas()
        return df[df["status"] == "ok"].reset_index(drop=True) if ok_only else df

    def labels(self) -> "pd.DataFrame":
        """Per case: ``case_index``, ``split``, ``status``, the label columns (``healthy``,
        ``fault_kind``, ``fault_gear``, ``fault_tooth``, ``fault_severity``) and the axes."""
        cols = ["case_index", "split", "status", *LABELS, *self.axes]
        return self.cases.select([c for c in dict.fromkeys(cols)]).to_pandas()

    @property
    def schemes(self) -> List[str]:
        """The split schemes stored as ``split_<scheme>`` columns (docs/dataset.md, Splits)."""
        return [c[len("split_"):] for c in self.cases.schema.names if c.startswith("split_")]

    def _split_column(self, scheme: Optional[str]) -> str:
        if scheme is None:
            return "split"
        if scheme not in self.schemes:
            from ._errors import ArgumentError

            raise ArgumentError(
                f"`scheme`: `{scheme}`: this dataset stores {', '.join(self.schemes)} (or None for its `split`)",
                argument="scheme",
            )
        return f"split_{scheme}"

    def split(self, scheme: Optional[str] = None) -> np.ndarray:
        """The side of every case (``train``, ``val``, ``test``, or None when the scheme leaves
        it out), in case order: the ``split`` column, or ``split_<scheme>``."""
        return np.asarray(self.cases.column(self._split_column(scheme)).to_pylist(), dtype=object)

    def features(
        self, split: Optional[str] = None, ok_only: bool = True, scheme: Optional[str] = None
    ) -> "pd.DataFrame":
        """The feature table (``feature_columns``) indexed by ``case_index``: the ok cases
        (``ok_only``) of ``split`` (default all) under ``scheme`` (default the ``split``
        column)."""
        _check_split(split)
        col = self._split_column(scheme)
        t = self.cases
        df = t.select(["case_index", col, "status", *self.feature_columns]).to_pandas()
        keep = np.ones(len(df), dtype=bool)
        if ok_only:
            keep &= (df["status"] == "ok").to_numpy()
        if split is not None:
            keep &= (df[col] == split).to_numpy()
        return df[keep].set_index("case_index").drop(columns=[col, "status"])

    def xy(
        self,
        label: str,
        split: Optional[str] = None,
        finite_only: bool = True,
        scheme: Optional[str] = None,
    ) -> Tuple[np.ndarray, np.ndarray, List[str]]:
        """A scikit-learn pair of the ok cases of ``split``: ``X`` (float64, one column per
        feature), ``y`` (the ``label`` column) and the feature names. ``finite_only`` leaves
        out the features that are NaN for some ok case of the whole dataset (undefined for
        it), so every split has the same columns. ``scheme`` picks the ``split_<scheme>``
        column instead of ``split``."""
        _check_split(split)
        col = self._split_column(scheme)
        if label not in self.cases.schema.names:
            from ._errors import ArgumentError

            raise ArgumentError(
                f"`label`: no column `{label}` in {self.path}; labels are {', '.join(LABELS)} and the axes {', '.join(self.axes)}",
                argument="label",
            )
        ok = self.features()
        names = list(ok.columns)
        x_all = ok.to_numpy(dtype=np.float64)
        if finite_only:
            keep = np.isfinite(x_all).all(axis=0)
            names = [n for n, k in zip(names, keep) if k]
        lab = self.cases.select(["case_index", col, label]).to_pandas().set_index("case_index")
        rows = ok.index if split is None else ok.index[lab.loc[ok.index, col].to_numpy() == split]
        return ok.loc[rows, names].to_numpy(dtype=np.float64), lab.loc[rows, label].to_numpy(), names

    def _waveform_table(self, signals: Optional[Sequence[str]], split: Optional[str]) -> Tuple["pa.Table", List[str]]:
        if not self.waveforms_path.is_dir():
            from ._errors import ArgumentError

            raise ArgumentError(
                f"`windows`: {self.path} has no waveforms (no [waveforms] in its spec)", argument="signals"
            )
        pq = _pq()
        files = sorted(self.waveforms_path.glob("*.parquet"))
        if not files:
            from ._errors import ArgumentError

            raise ArgumentError(
                f"`windows`: {self.waveforms_path} holds no rows (no case is ok yet)", argument="signals"
            )
        schema = pq.read_schema(files[0])
        stored = [f.name for f in schema if str(f.type).startswith("list")]
        names = list(signals) if signals is not None else stored
        unknown = [s for s in names if s not in stored]
        if unknown:
            from ._errors import ArgumentError

            raise ArgumentError(
                f"`signals`: {', '.join(unknown)} not among the stored waveforms {', '.join(stored)}",
                argument="signals",
            )
        t = pq.read_table(self.waveforms_path, columns=[c for c in schema.names if c not in stored or c in names])
        keys = ["case_index", "window_index"] if "window_index" in t.schema.names else ["case_index"]
        t = t.sort_by([(k, "ascending") for k in keys])
        return t, names

    def windows(
        self,
        signals: Optional[Sequence[str]] = None,
        split: Optional[str] = None,
        scheme: Optional[str] = None,
    ) -> Windows:
        """The waveforms as one ``(N, C, L)`` float32 array (:class:`Windows`): the windows of a
        spec with ``[waveforms] window``, else one row per ok case; the ``signals`` given (default
        all stored), of ``split`` (default all). Each signal's list column is flattened and
        reshaped (one copy out of Arrow's buffer into the array; no Python lists). ``scheme``
        picks the ``split_<scheme>`` column instead of ``split``."""
        _check_split(split)
        col = self._split_column(scheme)
        import pyarrow.compute as pc

        t, names = self._waveform_table(signals, split)
        labels = self.labels()
        if split is not None:
            if col in t.schema.names:
                t = t.filter(pc.equal(t.column(col), split))
            else:
                cases = self.cases.select(["case_index", col]).to_pandas()
                ids = cases.loc[cases[col] == split, "case_index"].to_numpy()
                t = t.filter(pc.is_in(t.column("case_index"), value_set=_pa().array(ids, _pa().uint64())))
        n = t.num_rows
        length = int(t.schema.field(names[0]).metadata[b"samples"])
        rate_hz = float(t.schema.field(names[0]).metadata[b"rate_hz"])
        x = np.empty((n, len(names), length), dtype=np.float32)
        for c, name in enumerate(names):
            col = t.column(name).combine_chunks()
            values = col.flatten().to_numpy(zero_copy_only=False)
            if values.size != n * length:
                raise ValueError(f"waveform `{name}`: rows of unequal length ({values.size} samples in {n} rows)")
            x[:, c, :] = values.reshape(n, length)
        index = t.drop_columns(names).to_pandas()
        index = index.merge(
            labels[["case_index", *[c for c in labels.columns if c not in index.columns]]],
            on="case_index",
            how="left",
        )
        return Windows(x, index, names, rate_hz)

    def torch_dataset(
        self,
        signals: Optional[Sequence[str]] = None,
        split: Optional[str] = None,
        label: Optional[str] = None,
        classes: Optional[Sequence[Any]] = None,
        scheme: Optional[str] = None,
    ) -> Any:
        """A ``torch.utils.data.Dataset`` over :meth:`windows`: item ``i`` is the ``(C, L)``
        float32 tensor of window ``i`` (a view of the array), with its class code (int64)
        when ``label`` names a column (the codes index ``dataset.classes``, by default the
        column's sorted values over the whole dataset, so every split shares them)."""
        try:
            import torch
        except ImportError as e:
            raise ImportError(
                "Dataset.torch_dataset needs PyTorch: pip install torch (CPU wheels: "
                "--index-url https://download.pytorch.org/whl/cpu)"
            ) from e
        w = self.windows(signals, split, scheme=scheme)
        y = None
        cls: List[Any] = []
        if label is not None:
            if classes is None:
                values = [None if _missing(v) else v for v in self.labels()[label].tolist()]
                classes = sorted(set(values), key=_sort_key)
            codes, cls = w.labels(label, classes)
            y = torch.from_numpy(codes)
        x = torch.from_numpy(w.x)

        class WindowDataset(torch.utils.data.Dataset):  # type: ignore[misc,name-defined]
            """Waveform windows of a gearsim dataset (``x[i]``, ``y[i]``)."""

            def __len__(self) -> int:
                return int(x.shape[0])

            def __getitem__(self, i: int) -> Any:
                return x[i] if y is None else (x[i], y[i])

        ds = WindowDataset()
        ds.windows = w  # type: ignore[attr-defined]
        ds.classes = cls  # type: ignore[attr-defined]
        return ds

    def hf(
        self, config: str = "cases", by_split: bool = False, scheme: Optional[str] = None, **kwargs: Any
    ) -> Any:
        """The Hugging Face view, through the card's ``configs``: ``config`` ``"cases"`` or
        ``"waveforms"``. Without ``by_split``, one ``Dataset`` of every row. With it, a
        ``DatasetDict`` of ``train``, ``validation`` and ``test`` by the ``split`` column (or
        ``split_<scheme>``): for the cases of a complete dataset, ``load_dataset(DIR)`` (or
        ``load_dataset(DIR, scheme)``) itself, from the split views in ``DIR.splits/``.
        ``kwargs`` go to ``load_dataset`` (``cache_dir``, ...)."""
        col = self._split_column(scheme)
        try:
            import datasets
        except ImportError as e:
            raise ImportError("Dataset.hf needs Hugging Face datasets: pip install datasets") from e
        path = str(self.path)
        names = self._hf_configs()
        if config == "cases":
            cut = scheme or "cases"
            if by_split and "all" in names and cut in names:
                return datasets.load_dataset(path, cut, **kwargs)
            config = "all" if "all" in names else "cases"
        d = datasets.load_dataset(path, config, split="all_rows", **kwargs)
        if not by_split:
            return d
        if col in d.column_names:
            split = np.asarray(d[col], dtype=object)
        else:
            lab = self.cases.select(["case_index", col]).to_pandas().set_index("case_index")[col]
            split = lab.loc[np.asarray(d["case_index"])].to_numpy()
        return datasets.DatasetDict(
            {hf: d.select(np.flatnonzero(split == s).tolist()) for s, hf in zip(SPLITS, HF_SPLITS)}
        )

    def _hf_configs(self) -> List[str]:
        """The config names the card's ``.huggingface.yaml`` lists."""
        try:
            text = (self.path / ".huggingface.yaml").read_text()
        except OSError:
            return []
        return [line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("- config_name:")]

    def __repr__(self) -> str:
        return f"Dataset({self.name!r}: {len(self)} cases, axes {self.axes}, {self.path})"


def _pa() -> Any:
    import pyarrow as pa

    return pa


def open(path: Union[str, "os.PathLike[str]"]) -> Dataset:  # noqa: A001 - the package's verb
    """Opens the dataset that ``gearsim sweep ... --out DIR`` (or ``gearsim.sweep``) wrote."""
    return Dataset(path)
