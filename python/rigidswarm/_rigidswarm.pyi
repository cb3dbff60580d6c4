"""Type stubs of the native module; the package's functions wrap it (see __init__.py)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

_Set = Union[Mapping[str, Union[bool, int, float, str]], Sequence[str], None]
_Path = Union[str, PathLike[str]]

class Scenario:
    """A validated scenario: what `swarm check` and `swarm sim` load."""

    @staticmethod
    def load(
        path: _Path, set: _Set = None, seed: Optional[int] = None, duration: Optional[float] = None
    ) -> "Scenario":
        """Reads a scenario file, applies `set` (as `--set`: a dict or "KEY=VALUE" strings),
        then `seed` and `duration`, and validates it. ValueError names the key and value."""
    @staticmethod
    def from_toml(
        text: str,
        set: _Set = None,
        seed: Optional[int] = None,
        duration: Optional[float] = None,
        origin: str = "<string>",
    ) -> "Scenario":
        """As `load`, from TOML text; `origin` names it in messages."""
    def with_overrides(
        self, set: _Set = None, seed: Optional[int] = None, duration: Optional[float] = None
    ) -> "Scenario":
        """The same scenario with further overrides, validated again."""
    def check(self) -> Dict[str, Any]:
        """`swarm check`: the start checks that need the obstacles (ValueError with
        `swarm`'s message when refused) and what it prints: `lines` as (label, text)
        pairs, the start's `lambda7`, `lambda8`, `lambda_max`, `edges`, `gram_min`,
        `gram_max`, and `scenario`, `n`, `special`, `operators`, `estimator`, `warnings`."""
    def to_toml(self) -> str:
        """The resolved scenario (defaults filled in) as TOML, as a run's config.toml."""
    def to_dict(self) -> Dict[str, Any]:
        """The resolved scenario as nested dicts and lists."""
    def get(self, key: str) -> Any:
        """One resolved value by its dotted key ("controller.warmup"); KeyError if none."""
    @property
    def name(self) -> str: ...
    @property
    def n(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def overrides(self) -> List[str]: ...

def rigidity(
    positions: Sequence[Sequence[float]],
    edges: Optional[Sequence[Sequence[int]]] = None,
    weights: Optional[Sequence[float]] = None,
    params: Optional[str] = None,
) -> str: ...
def simulate(scenario: Scenario, out: _Path, force: bool = False, report: bool = True) -> str: ...
def load_run(path: _Path) -> Dict[str, Any]: ...
def batch(
    scenarios: Sequence[Scenario], out: _Path, jobs: Optional[int] = None
) -> List[Tuple[str, Optional[str], Optional[str], str]]: ...
