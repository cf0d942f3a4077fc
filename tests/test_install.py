"""A non-editable install from a clean copy runs `afe-lab run paper-sim1` after the
source tree is deleted: robots/ and lessons/ ship inside the package."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def dependency_dirs() -> list[str]:
    """The site-packages folders of the interpreter running the tests (not the checkout)."""
    return [p for p in sys.path if p.endswith(("site-packages", "dist-packages"))
            and os.path.isdir(p) and not p.startswith(str(ROOT))]


def share_dependencies(python: Path) -> None:
    """Make ``dependency_dirs()`` site folders of the environment of ``python``, after
    its own (a ``.pth`` file: their own ``.pth`` files are read too, as a venv with
    system site-packages would)."""
    purelib = subprocess.run([str(python), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"], capture_output=True,
                             text=True, check=True).stdout.strip()
    lines = [f"import site; site.addsitedir({d!r})" for d in dependency_dirs()]
    Path(purelib, "zz-afe-lab-test-dependencies.pth").write_text("\n".join(lines) + "\n")


def test_installed_package_runs_without_the_source_tree(tmp_path):
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for name in files:
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    # the installed copy, not the source tree that tests/conftest.py puts on PYTHONPATH
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    # the dependencies are those of the interpreter running the tests (a virtual
    # environment's or the system's: "system site-packages" of a venv made from inside
    # another venv would be the base Python's, without them); afe_lab itself comes from
    # the new environment, whose own site-packages come first on its path
    share_dependencies(py)
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps",
                    "--disable-pip-version-check", str(src)], check=True, timeout=600, env=env)
    shutil.rmtree(src)
    where = subprocess.run([str(py), "-c", "import afe_lab; print(afe_lab.__file__)"],
                           capture_output=True, text=True, check=True, cwd=tmp_path,
                           env=env).stdout
    assert str(env_dir) in where and str(ROOT) not in where
    out = tmp_path / "out"
    proc = subprocess.run([str(env_dir / "bin" / "afe-lab"), "run", "paper-sim1", "--out",
                           str(out), "--quiet"], capture_output=True, text=True, timeout=900,
                          cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["robot"] == "scara"
    with open(out / "trace.csv") as fh:
        header = next(csv.reader(fh))
    assert header == ["t", "x", "x_des", "f_x", "f_x_hat", "y", "y_des", "f_y", "f_y_hat",
                      "f_x_des", "xi_x_hat", "xi_x_true", "phi_m2_hat", "phi_m2_true",
                      "contact"]
    assert (out / "report.html").stat().st_size > 100_000  # plotly.js is inlined
    # the exercises ship too: their list, and a starter with its text and notebook
    listing = subprocess.run([str(env_dir / "bin" / "afe-lab"), "exercises", "--json"],
                             capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert [e["name"] for e in json.loads(listing.stdout)] == [
        "afe-update", "force-loop", "adaptive-position", "momentum-observer"]
    work = tmp_path / "work"
    subprocess.run([str(env_dir / "bin" / "afe-lab"), "exercise", "new", "afe-update", "--out",
                    str(work)], check=True, capture_output=True, timeout=300, cwd=tmp_path,
                   env=env)
    assert sorted(p.name for p in work.iterdir()) == ["afe-update.ipynb", "afe-update.md",
                                                      "afe-update.py"]
    assert sys.executable  # the test ran in the project's interpreter
