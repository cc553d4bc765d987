"""skipsim from Python: the robot that skips stones, run through the same code as the
``skipsim`` program.

- :func:`run` runs a scenario, an SSP system or an FMU and returns a :class:`Run` (its
  summary, its table as a pandas DataFrame or an Arrow table, its 3-D replay);
- :func:`sweep` runs a sweep (resuming an unfinished one) and returns its table;
- :func:`plan` plans a throw without simulating;
- :func:`optimize` searches for the throw that skips most.

Every keyword is the program's option of the same name (``stop_time`` is ``--stop-time``),
checked by the program's own parser: a value it refuses raises :class:`ScenarioError` with
its message. Failures raise a subclass of :class:`Error` by kind: :class:`ScenarioError`
(what was given), :class:`FmuError` (an FMU), :class:`RunError` (the simulation),
:class:`OutputError` (writing files). While a run steps the GIL is released; Ctrl-C stops
it, writes what it has and raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

from . import _native
from ._native import Error, FmuError, OutputError, RunError, ScenarioError

__all__ = [
    "run",
    "sweep",
    "plan",
    "optimize",
    "Run",
    "Error",
    "ScenarioError",
    "FmuError",
    "RunError",
    "OutputError",
]
__version__: str = _native.__version__

PathLike = Union[str, "os.PathLike[str]"]


def _value(v: Any) -> str:
    """A value as the program's command line writes it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _path(name: str, value: Any) -> Optional[str]:
    """A path keyword as text (None stays None); anything else is refused naming it."""
    if value is None:
        return None
    try:
        return os.fspath(value)
    except TypeError:
        raise TypeError(
            f"{name}: expected a path (str or os.PathLike), not {type(value).__name__}"
        ) from None


def _flag(argv: list, name: str, value: Any) -> None:
    """Appends ``--name value`` (``--name`` alone for True; nothing for None or False)."""
    if value is None or value is False:
        return
    opt = "--" + name.replace("_", "-")
    if value is True:
        argv.append(opt)
    elif isinstance(value, (list, tuple)):
        for v in value:
            argv.extend([opt, _value(v)])
    else:
        argv.extend([opt, _value(value)])


class _Bar:
    """A tqdm bar when asked for (``progress=True``), fed by the native progress calls."""

    def __init__(self, enabled: bool, unit: str):
        self.bar = None
        self.enabled = enabled
        self.unit = unit

    def __call__(self, done: float, total: Optional[float]) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm.auto import tqdm  # only when progress is asked for

            self.bar = tqdm(total=total, unit=self.unit)
        self.bar.n = done
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Run:
    """A finished run: :attr:`summary` (summary.json's content), :meth:`table`,
    :meth:`replay`, :attr:`out` (its folder, if one was written)."""

    def __init__(self, native: Any):
        self._native = native
        self.summary: dict = json.loads(native.summary_json)
        self.out: Optional[Path] = Path(native.out) if native.out is not None else None
        self.plots: list = [Path(p) for p in native.plots]
        self._replay = Path(native.replay) if native.replay is not None else None

    @property
    def names(self) -> list:
        """The recorded variables, in the table's column order (after ``time``)."""
        return list(self._native.names)

    def _arrays(self):
        import numpy as np

        times = np.frombuffer(self._native.times, dtype="<f8")
        values = np.frombuffer(self._native.values, dtype="<f8")
        m = len(self._native.names)
        return times, values.reshape((len(times), m)) if m else values.reshape((len(times), 0))

    def table(self, to_arrow: bool = False):
        """The recorded table, ``time`` then every recorded variable, as a pandas DataFrame
        (or, with ``to_arrow=True``, a pyarrow Table), from the run's own float64 values
        (no CSV round trip: every value the run recorded, bit for bit)."""
        times, values = self._arrays()
        names = self.names
        if to_arrow:
            import pyarrow as pa

            cols = [pa.array(times)] + [pa.array(values[:, j]) for j in range(len(names))]
            return pa.table(cols, names=["time"] + names)
        import pandas as pd

        frame = pd.DataFrame(values, columns=names, copy=True)
        frame.insert(0, "time", times.copy())
        return frame

    def replay(self):
        """The 3-D replay: shown inline in Jupyter (an IPython HTML display object of the
        page), its path elsewhere; None when the run wrote none."""
        if self._replay is None:
            return None
        try:
            get_ipython  # type: ignore[name-defined]  # noqa: B018
        except NameError:
            return self._replay
        from IPython.display import IFrame

        return IFrame(src=os.path.relpath(self._replay), width="100%", height=600)

    @property
    def status(self) -> str:
        return self.summary.get("status", "")

    def _repr_html_(self) -> str:
        s = self.summary
        rock = s.get("rockskip") or {}
        rows = [
            ("system", s.get("system")),
            ("end", f"{s.get('end')} at t = {s.get('end_s')} s"),
            ("status", s.get("status")),
            ("skips", rock.get("skips")),
            ("distance (m)", rock.get("distance_m")),
            ("folder", self.out),
        ]
        body = "".join(
            f"<tr><th style='text-align:left'>{k}</th><td>{v}</td></tr>"
            for k, v in rows
            if v is not None
        )
        return f"<table>{body}</table>"

    def __repr__(self) -> str:
        return f"<skipsim.Run {self.summary.get('system')!r}: {self.status}, folder {self.out}>"


def run(
    path: Optional[PathLike] = None,
    set: Optional[Mapping[str, Any]] = None,
    stop_time: Optional[float] = None,
    step: Optional[float] = None,
    out: Optional[PathLike] = None,
    replay: bool = True,
    outputs: Optional[Sequence[str]] = None,
    format: str = "csv",
    timing: bool = False,
    no_events: bool = False,
    fmu_log: bool = False,
    step_timeout: Optional[float] = None,
    progress: bool = False,
) -> Run:
    """Runs a scenario (.toml), an SSP system (.ssp/.ssd) or an FMU, as ``skipsim run``.

    - ``path``: the file (None: the default scenario, scenarios/default.toml);
    - ``set``: parameter or start values, ``{"rock.mass": 0.06}`` (``--set``);
    - ``stop_time``, ``step`` (s); ``outputs``: the variables to record;
    - ``out``: a folder for results.csv (or .parquet, by ``format``: csv, parquet, both),
      summary.json, plots and the replay; None writes nothing (the results stay in memory);
    - ``replay``: record the sampled track for the 3-D replay;
    - ``progress``: a tqdm bar of the simulated time.

    Returns a :class:`Run`. A run that fails while stepping raises :class:`RunError` (its
    ``run`` attribute is the :class:`Run` with what was recorded); Ctrl-C stops the run,
    writes what it has and raises ``KeyboardInterrupt``.
    """
    argv: list = [] if path is None else [_path("path", path)]
    for k, v in (set or {}).items():
        argv.extend(["--set", f"{k}={_value(v)}"])
    _flag(argv, "stop_time", stop_time)
    _flag(argv, "step", step)
    _flag(argv, "out", _path("out", out))
    _flag(argv, "no_replay", not replay)
    _flag(argv, "output", list(outputs or []))
    _flag(argv, "format", format)
    _flag(argv, "timing", timing)
    _flag(argv, "no_events", no_events)
    _flag(argv, "fmu_log", fmu_log)
    _flag(argv, "step_timeout", step_timeout)
    bar = _Bar(progress, "s")
    try:
        native = _native.run(argv, out is not None, (lambda p: bar(p[0], p[1])) if progress else None)
    finally:
        bar.close()
    r = Run(native)
    if r.status == "interrupted":
        raise KeyboardInterrupt(f"interrupted at t = {r.summary.get('end_s')} s; results in {r.out}")
    if r.status == "failed":
        e = RunError(f"{r.summary.get('system')}: {r.summary.get('end')}")
        e.run = r
        raise e
    return r


def sweep(
    path: PathLike,
    jobs: Optional[int] = None,
    out: PathLike = "results/sweep",
    samples: Optional[int] = None,
    shard: Optional[str] = None,
    fresh: bool = False,
    replay: Iterable[int] = (),
    format: str = "csv",
    progress: bool = False,
):
    """Runs a sweep (a sweep .toml) as ``skipsim sweep`` into ``out`` and returns its table
    (sweep.csv) as a pandas DataFrame. An unfinished run in ``out`` is resumed (``fresh``
    starts over); Ctrl-C keeps the finished throws in the journal and raises
    ``KeyboardInterrupt``."""
    import pandas as pd

    argv = [_path("path", path)]
    _flag(argv, "out", _path("out", out))
    _flag(argv, "jobs", jobs)
    _flag(argv, "samples", samples)
    _flag(argv, "shard", shard)
    _flag(argv, "fresh", fresh)
    _flag(argv, "format", format)
    replay = list(replay)
    if replay:
        argv.extend(["--replay", ",".join(str(k) for k in replay)])
    argv.append("--quiet")
    bar = _Bar(progress, "throws")
    try:
        table, _lines = _native.sweep(argv, (lambda p: bar(p[0], p[1])) if progress else None)
    finally:
        bar.close()
    return pd.read_csv(table, keep_default_na=False, na_values=[""], dtype={"status": str, "end": str})


def plan(
    speed: float,
    height: float,
    attack: float,
    robot: Optional[str] = None,
    hand: Optional[str] = None,
    heading: Optional[float] = None,
    elevation: Optional[float] = None,
    spin: Optional[float] = None,
    max_roll: Optional[float] = None,
    limits: Optional[str] = None,
    no_max_speed: bool = False,
) -> dict:
    """Plans a throw without simulating, as ``skipsim plan`` (speed m/s, height m, angles in
    degrees, spin in rev/s as the program takes them) and returns its JSON as a dict."""
    argv: list = []
    for k, v in [
        ("speed", speed),
        ("height", height),
        ("attack", attack),
        ("robot", robot),
        ("hand", hand),
        ("heading", heading),
        ("elevation", elevation),
        ("spin", spin),
        ("max_roll", max_roll),
        ("limits", limits),
        ("no_max_speed", no_max_speed),
    ]:
        _flag(argv, k, v)
    return json.loads(_native.plan(argv))


def optimize(
    path: PathLike,
    out: PathLike = "results/optimize",
    budget: Optional[int] = None,
    seed: Optional[int] = None,
    method: Optional[str] = None,
    compare_random: bool = False,
    grid: Optional[PathLike] = None,
    jobs: Optional[int] = None,
    fresh: bool = False,
) -> dict:
    """Searches for the best throw of a problem (an optimize .toml), as ``skipsim
    optimize``, into ``out`` (resuming an unfinished run); returns optimize.json as a dict
    (its ``best`` the best candidate with its throws' statistics)."""
    argv = [_path("path", path)]
    _flag(argv, "out", _path("out", out))
    _flag(argv, "budget", budget)
    _flag(argv, "seed", seed)
    _flag(argv, "method", method)
    _flag(argv, "compare_random", compare_random)
    _flag(argv, "grid", _path("grid", grid))
    _flag(argv, "jobs", jobs)
    _flag(argv, "fresh", fresh)
    argv.append("--quiet")
    summary, _lines = _native.optimize(argv)
    return json.loads(summary)
