"""The peer benchmarks' own venvs (not the test venv, never used by CI): a benchmark script
calls `ensure(venv, packages)` first and is re-run inside that venv, created with the
packages from PyPI the first time."""
import os
import subprocess
import sys
from pathlib import Path


def ensure(venv: Path, packages: list[str]) -> None:
    """Re-runs the calling script in `venv`, creating it (pip install `packages`) if needed."""
    py = venv / "bin" / "python"
    if Path(sys.prefix).resolve() == venv.resolve():
        return
    if not py.exists():
        print(f"bench: creating {venv} with {', '.join(packages)} from PyPI (once)", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run(
            [str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *packages],
            check=True,
        )
    os.execv(str(py), [str(py), sys.argv[0], *sys.argv[1:]])
