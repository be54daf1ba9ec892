"""The README's commands and example cannot go stale: CI runs the same test command,
and the Python example runs here."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1)
    test_cmd = [l.split("#")[0].strip() for l in block.splitlines() if "pytest" in l][0]
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_cmd in [l.strip() for l in ci.splitlines()]
    main_cmd = [l.split("#")[0].strip() for l in block.splitlines() if "demo" in l][0]
    assert main_cmd == 'pip install ".[cli]" && meshslide demo'


def test_the_python_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "face_slid.obj").stat().st_size > 0
