"""Issue 17 for haql-grid: one-line errors naming the file (binary map, unwritable output), the map size limit."""

import subprocess
import sys

from haql_core import cli


def _run(*argv):
    return subprocess.run([sys.executable, "-m", "haql_core.cli", *argv], capture_output=True, text=True, timeout=120)


def _one_line(r, code=2) -> str:
    lines = [s for s in r.stderr.splitlines() if s.strip()]
    assert r.returncode == code and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_binary_grid_map_error_names_the_file(tmp_path):
    m = tmp_path / "binary.txt"
    m.write_bytes(b"\xff\xfe\x00\x01" * 64)
    assert str(m) in _one_line(_run("learn", "--map", str(m), "--sessions", "1", "--episodes", "1"))


def test_grid_map_over_the_size_limit_needs_force(tmp_path, monkeypatch):
    m = tmp_path / "big.txt"
    m.write_text(("." * 40 + "\n") * 39 + "G" + "." * 39 + "\n")
    r = _run("learn", "--map", str(m), "--sessions", "1", "--episodes", "1", "--max-steps", "10")
    assert r.returncode == 0, r.stderr  # 1,600 cells: far below the limit
    monkeypatch.setattr(cli, "MAX_MAP_CELLS", 1000)
    assert cli.main(["learn", "--map", str(m), "--sessions", "1", "--episodes", "1", "--max-steps", "10"]) == 2
    assert (
        cli.main(["learn", "--map", str(m), "--sessions", "1", "--episodes", "1", "--max-steps", "10", "--force"]) == 0
    )


def test_unwritable_outputs_are_one_line(tmp_path):
    """A file where a directory must be (the tests run as root, which ignores permissions)."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    line = _one_line(_run("fig61", "--structure-episodes", "1", "--out", str(blocker / "fig")))
    assert str(blocker) in line and "not a directory" in line
    out = tmp_path / "grid"
    out.mkdir()
    (out / "6.2.2").write_text("a file where the experiment's directory goes")
    line = _one_line(_run("reproduce", "6.2.2", "--sessions", "2", "--episodes", "15", "--out", str(out)))
    assert str(out / "6.2.2") in line


def test_no_space_left_is_one_line_naming_the_path(capsys):
    """ENOSPC anywhere under a command (here: /dev/full as the output file) is one line with the fix."""
    from haql_core.cli_errors import cli_main

    @cli_main("tool")
    def main():
        with open("/dev/full", "w") as f:
            f.write("x" * 10000)
            f.flush()
        return 0

    assert main() == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tool: error:") and "no space left" in err and len(err.splitlines()) == 1
