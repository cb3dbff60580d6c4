"""rigidswarm from Python: the rigidity figures of a framework, scenarios, in-process runs,
run directories and batches, as numpy arrays.

Every function calls the library code of the ``swarm`` command that does the same thing:
``rigidity`` is ``swarm rigidity``, ``Scenario.check`` is ``swarm check``, ``simulate`` is
``swarm sim``, ``load_run`` reads a run directory as ``swarm report`` does, ``batch`` is
``swarm batch``'s machinery. The numbers, the files and the refusals are the same: bad
input raises ``ValueError`` with the message ``swarm`` prints.

    >>> import rigidswarm
    >>> scenario = rigidswarm.Scenario.load("configs/paper-six-quadrotors.toml", duration=10)
    >>> run = rigidswarm.simulate(scenario)
    >>> run.lambda7.min() > run.summary["lambda_min"]
    True
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _rigidswarm
from ._rigidswarm import Scenario

__all__ = [
    "Scenario",
    "Run",
    "BatchResult",
    "rigidity",
    "simulate",
    "load_run",
    "batch",
]

PathLike = Union[str, "os.PathLike[str]"]


def rigidity(
    positions: Any,
    edges: Optional[Any] = None,
    weights: Optional[Any] = None,
    *,
    params: Optional[Mapping[str, float]] = None,
) -> Dict[str, Any]:
    """The rigidity figures of a weighted 3-D framework: what ``swarm rigidity`` answers.

    positions: n x 3 metres (n >= 3). edges: pairs of 0-based indices (default: the
    complete graph). weights: one weight >= 0 per edge (default: 1 each). params: a
    scenario's ``[weights]`` table (``sensing_range``, ``formation_distance``, ...;
    missing keys take their defaults): the weights of eq. 11 without obstacles, instead
    of ``weights``.

    Returns a dict with the keys of ``swarm rigidity``'s JSON: ``n``, ``lambda7``,
    ``lambda8`` (None for n = 3), ``rank``, ``infinitesimally_rigid``, ``eigenvalues``
    (3n, ascending), ``eigenvector`` (n x 3, unit, the eigenvector of lambda7),
    ``gradient`` (n x 3, d lambda7 / d p_i with the weights held fixed; None when lambda7
    is not simple), ``edges`` (m x 2) and ``weights`` (m), arrays as numpy.

    Raises ValueError for a framework ``swarm rigidity`` refuses (NaN, an index out of
    range, a duplicate edge, a negative weight, ...).
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"invalid framework: positions: expected n x 3, got shape {p.shape}")
    e = None
    if edges is not None:
        e_arr = np.asarray(edges)
        if e_arr.size == 0:
            e = []
        else:
            if e_arr.ndim != 2 or e_arr.shape[1] != 2:
                raise ValueError(f"invalid framework: edges: expected m x 2, got shape {e_arr.shape}")
            if not np.issubdtype(e_arr.dtype, np.integer) or (e_arr < 0).any():
                raise ValueError("invalid framework: edges: expected indices >= 0")
            e = e_arr.tolist()
    w = None if weights is None else np.asarray(weights, dtype=float).ravel().tolist()
    params_json = None
    if params is not None:
        params_json = json.dumps(dict(params), allow_nan=False)
    report = json.loads(_rigidswarm.rigidity(p.tolist(), e, w, params_json))
    for key in ("eigenvalues", "weights"):
        report[key] = np.asarray(report[key], dtype=float)
    report["eigenvector"] = np.asarray(report["eigenvector"], dtype=float).reshape(-1, 3)
    report["edges"] = np.asarray(report["edges"], dtype=np.int64).reshape(-1, 2)
    if report["gradient"] is not None:
        report["gradient"] = np.asarray(report["gradient"], dtype=float).reshape(-1, 3)
    return report


def _columns(table: Mapping[str, Any]) -> Tuple[List[str], np.ndarray]:
    header = list(table["header"])
    data = np.frombuffer(table["columns"], dtype="<f8").reshape(len(header), table["rows"])
    return header, data


def _per(header: List[str], data: np.ndarray, names: Sequence[str]) -> np.ndarray:
    index = {h: k for k, h in enumerate(header)}
    return data[[index[name] for name in names]]


@dataclass
class Run:
    """One run directory, read as ``swarm report`` reads it.

    Time series have one row per logged instant (``rates.log_hz``); n is the team size.

    t: [T] s. positions, references, velocities: [T, n, 3] true positions (m), the
    velocity references the robots track and their velocities (m/s). estimates: [T, n, 3]
    each agent's position estimate in the common frame; commands: [T, n, 3] each agent's
    velocity command. lambda7, lambda8: [T] the true weighted rigidity eigenvalues;
    lambda7_hat, lambda8_hat, lambda7_bound: [T, n] each agent's estimates and the
    certificate on its lambda7 estimate (NaN where it has none); e_lambda, e_lambda_rel:
    [T] the estimate's error (absolute, relative; NaN where undefined). edges: [T] the
    number of links with a positive weight. weights: the long-form ``weights.csv`` as
    arrays ``t``, ``u``, ``v``, ``w``. events: (t, kind, subject, detail) tuples.
    summary: ``summary.json`` as a dict. config: the resolved scenario TOML.
    """

    path: Optional[str]
    name: str
    n: int
    t: np.ndarray
    positions: np.ndarray
    references: np.ndarray
    velocities: np.ndarray
    estimates: np.ndarray
    commands: np.ndarray
    lambda7: np.ndarray
    lambda8: np.ndarray
    lambda7_hat: np.ndarray
    lambda8_hat: np.ndarray
    lambda7_bound: np.ndarray
    e_lambda: np.ndarray
    e_lambda_rel: np.ndarray
    edges: np.ndarray
    weights: Dict[str, np.ndarray]
    events: List[Tuple[float, str, str, str]]
    summary: Dict[str, Any]
    config: str
    tables: Dict[str, Tuple[List[str], np.ndarray]] = field(repr=False, default_factory=dict)

    def to_pandas(self) -> "Any":
        """``rigidity.csv``, ``truth.csv`` and ``agents.csv`` side by side as one pandas
        DataFrame indexed by ``t_s``, with the files' own column names. Needs pandas."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from e
        frames = []
        for name in ("rigidity", "truth", "agents"):
            header, data = self.tables[name]
            frames.append(pd.DataFrame(data[1:].T, columns=header[1:], index=data[0]))
        frame = pd.concat(frames, axis=1)
        frame.index.name = "t_s"
        return frame

    def weights_frame(self) -> "Any":
        """``weights.csv`` (t_s, u, v, w) as a pandas DataFrame. Needs pandas."""
        import pandas as pd

        return pd.DataFrame(
            {
                "t_s": self.weights["t"],
                "u": self.weights["u"].astype(np.int64),
                "v": self.weights["v"].astype(np.int64),
                "w": self.weights["w"],
            }
        )

    def __repr__(self) -> str:
        return (
            f"Run({self.name!r}, n={self.n}, {len(self.t)} instants to t = "
            f"{self.t[-1] if len(self.t) else 0:.3f} s, path={self.path!r})"
        )


def _run_from(raw: Mapping[str, Any], path: Optional[str]) -> Run:
    n = int(raw["n"])
    rig_h, rig = _columns(raw["rigidity"])
    tru_h, tru = _columns(raw["truth"])
    agt_h, agt = _columns(raw["agents"])

    def blocks(header, data, prefix, quantities):
        names = [f"{prefix}{i}_{q}" for i in range(n) for q in quantities]
        return np.ascontiguousarray(_per(header, data, names).T.reshape(-1, n, len(quantities)))

    def per_agent(stem):
        return np.ascontiguousarray(_per(rig_h, rig, [f"{stem}_{i}" for i in range(n)]).T)

    col = {h: k for k, h in enumerate(rig_h)}
    weights = {k: np.frombuffer(raw["weights"][k], dtype="<f8") for k in ("t", "u", "v", "w")}
    return Run(
        path=path,
        name=raw["name"],
        n=n,
        t=rig[0].copy(),
        positions=blocks(tru_h, tru, "robot", ("x_m", "y_m", "z_m")),
        references=blocks(tru_h, tru, "robot", ("ref_x_m", "ref_y_m", "ref_z_m")),
        velocities=blocks(tru_h, tru, "robot", ("vx_mps", "vy_mps", "vz_mps")),
        estimates=blocks(agt_h, agt, "agent", ("px_hat_m", "py_hat_m", "pz_hat_m")),
        commands=blocks(agt_h, agt, "agent", ("cmd_x_mps", "cmd_y_mps", "cmd_z_mps")),
        lambda7=rig[col["lambda7"]].copy(),
        lambda8=rig[col["lambda8"]].copy(),
        lambda7_hat=per_agent("lambda7_hat"),
        lambda8_hat=per_agent("lambda8_hat"),
        lambda7_bound=per_agent("lambda7_bound"),
        e_lambda=rig[col["e_lambda"]].copy(),
        e_lambda_rel=rig[col["e_lambda_rel"]].copy(),
        edges=rig[col["edges"]].astype(np.int64),
        weights=weights,
        events=[tuple(e) for e in raw["events"]],
        summary=json.loads(raw["summary"]),
        config=raw["config"],
        tables={"rigidity": (rig_h, rig), "truth": (tru_h, tru), "agents": (agt_h, agt)},
    )


def load_run(path: PathLike) -> Run:
    """Reads any run directory — of ``swarm sim``, ``swarm launch`` (several processes or
    hosts) or ``simulate`` — with the checks of ``swarm report``: a directory it refuses
    raises ValueError with its message. A run killed before it wrote ``summary.json`` is
    read up to its last whole instant, its summary recomputed from the CSVs."""
    path = os.fspath(path)
    return _run_from(_rigidswarm.load_run(path), path)


def simulate(
    scenario: Scenario,
    out: Optional[PathLike] = None,
    *,
    force: bool = False,
    report: bool = True,
) -> Run:
    """Runs the scenario in this process, as ``swarm sim`` does (the same numbers, bit for
    bit), with the interpreter released while it runs.

    out: the run directory to write (refused if it holds files, unless ``force``), with the
    plots and ``report.html`` when ``report``; without it the run goes to a temporary
    directory that is removed once read (``Run.path`` is then None).

    Ctrl-C ends the run early with every file written (``summary["completed"]`` is False)
    and raises KeyboardInterrupt. A run whose state stopped being finite raises
    RuntimeError (its files are written); an unsound run returns normally, its failures in
    ``summary["failures"]``.
    """
    if out is None:
        scratch = tempfile.mkdtemp(prefix="rigidswarm-")
        try:
            target = os.path.join(scratch, "run")
            _rigidswarm.simulate(scenario, target, False, False)
            return _run_from(_rigidswarm.load_run(target), None)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    target = os.fspath(out)
    _rigidswarm.simulate(scenario, target, force, report)
    return load_run(target)


@dataclass
class BatchResult:
    """One run of a batch: its scenario's name and seed, its status (``sound``,
    ``unsound``, ``diverged``, ``stopped``, ``error`` or ``not_started``, as in
    ``batch.csv``), its summary (None without one), the error of a run that could not
    start, and its run directory."""

    name: str
    seed: int
    status: str
    summary: Optional[Dict[str, Any]]
    error: Optional[str]
    path: str

    def load(self) -> Run:
        """The run directory, read (a batch without ``out`` removed its directories)."""
        return load_run(self.path)


def batch(
    scenarios: Union[Scenario, Iterable[Scenario]],
    seeds: Optional[Iterable[int]] = None,
    *,
    jobs: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> List[BatchResult]:
    """Runs many scenarios in this process, ``jobs`` at a time (default: the machine's
    cores), with ``swarm batch``'s machinery.

    scenarios: one Scenario with ``seeds`` (one run per seed, as ``swarm batch --seeds``),
    or several Scenario objects (a suite: each with its own seed). out: where the run
    directories go (``<k>-<name>-s<seed>/`` each, kept); without it, a temporary
    directory, removed at the end (the summaries are in the results). Returns one BatchResult per run, in order.
    Ctrl-C stops the runs in flight, starts no more, and raises KeyboardInterrupt.
    """
    if isinstance(scenarios, Scenario):
        if seeds is None:
            raise ValueError("batch: one scenario needs seeds=[...] (or pass a list of scenarios)")
        todo = [scenarios.with_overrides(seed=int(s)) for s in seeds]
    else:
        if seeds is not None:
            raise ValueError("batch: seeds= goes with one scenario; a list of scenarios carries its own")
        todo = list(scenarios)
        if not all(isinstance(s, Scenario) for s in todo):
            raise ValueError("batch: expected Scenario objects")
    if not todo:
        return []
    scratch = None
    if out is None:
        scratch = tempfile.mkdtemp(prefix="rigidswarm-batch-")
        target = scratch
    else:
        target = os.fspath(out)
    try:
        rows = _rigidswarm.batch(todo, target, jobs)
        return [
            BatchResult(
                name=s.name,
                seed=s.seed,
                status=status,
                summary=None if summary is None else json.loads(summary),
                error=error,
                path=os.fspath(path),
            )
            for s, (status, summary, error, path) in zip(todo, rows)
        ]
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
