"""Type hints of the native part of the skipsim module (PyO3). Use the wrappers in
``skipsim`` (run, sweep, plan, optimize); these take the program's command line."""

from typing import Any, Callable, Optional

__version__: str

class Error(Exception): ...
class ScenarioError(Error): ...
class FmuError(Error): ...
class RunError(Error): ...
class OutputError(Error): ...

class RunResult:
    summary_json: str
    names: list[str]
    times: bytes
    values: bytes
    out: Optional[str]
    replay: Optional[str]
    plots: list[str]

def run(
    argv: list[str], write: bool, progress: Optional[Callable[[tuple[float, Optional[float]]], Any]] = None
) -> RunResult: ...
def sweep(
    argv: list[str], progress: Optional[Callable[[tuple[int, int, int]], Any]] = None
) -> tuple[str, list[str]]: ...
def plan(argv: list[str]) -> str: ...
def optimize(argv: list[str]) -> tuple[str, list[str]]: ...
