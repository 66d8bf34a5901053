"""tools/compare_runs.py: the check of a refactor's run against a frozen run (no scene is run here)."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "compare_runs.py"
_spec = importlib.util.spec_from_file_location("compare_runs", TOOL)
compare_runs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare_runs)

HEADER = "step,pressure,volume,label,note\n"
ROWS = ["0,0,1.0,start,\n", "1,0.125,1.5,mid,x\n", "2,0.25,2.0,end,\n", "3,nan,2.5,end,\n"]


def _write(root, rows=ROWS, header=HEADER, name="obs.csv"):
    for run in ("sceneA", "sceneB"):
        d = root / run
        d.mkdir(parents=True, exist_ok=True)
        (d / name).write_text(header + "".join(rows))
        (d / "sub").mkdir(exist_ok=True)
        (d / "sub" / "table.csv").write_text("a,b\n1,2\n3,4\n")
        (d / "summary.json").write_text('{"wall_s": %d}' % len(str(root)))  # ignored: not a CSV
    return root


@pytest.fixture
def ref(tmp_path):
    return _write(tmp_path / "A")


def _run(a, b, *extra):
    return compare_runs.main([str(a), str(b), *extra])


def test_identical_folders_match(ref, tmp_path, capsys):
    other = _write(tmp_path / "B")
    assert _run(ref, other) == 0
    out = capsys.readouterr().out
    assert out.count("OK") == 4 and "FAIL" not in out
    assert _run(ref / "sceneA", other / "sceneA") == 0  # a single run folder, too


def test_rounding_within_rtol_and_zero_floor(ref, tmp_path):
    rows = ["0,1e-20,1.0000000000001,start,\n"] + ROWS[1:]  # exact 0 vs 1e-20: column scale 0.25
    assert _run(ref, _write(tmp_path / "B", rows=rows)) == 0


def test_change_of_1e8_in_one_cell_fails(ref, tmp_path, capsys):
    rows = list(ROWS)
    rows[2] = "2,0.25,2.00000002,end,\n"
    assert _run(ref, _write(tmp_path / "B", rows=rows)) == 1
    out = capsys.readouterr().out
    assert "FAIL sceneA/obs.csv: column 'volume' rel diff 1e-08 at row 3" in out
    assert _run(ref, tmp_path / "B", "--rtol", "1e-7") == 0


def test_changed_text_or_nan_fails(ref, tmp_path):
    assert _run(ref, _write(tmp_path / "B", rows=ROWS[:3] + ["3,nan,2.5,END,\n"])) == 1
    assert _run(ref, _write(tmp_path / "C", rows=ROWS[:3] + ["3,0.5,2.5,end,\n"])) == 1


def test_missing_column_fails(ref, tmp_path, capsys):
    header = "step,pressure,volume,label\n"
    rows = [r.rsplit(",", 1)[0] + "\n" for r in ROWS]
    assert _run(ref, _write(tmp_path / "B", rows=rows, header=header)) == 1
    assert "only in A ['note']" in capsys.readouterr().out


def test_missing_file_fails(ref, tmp_path, capsys):
    other = _write(tmp_path / "B")
    (other / "sceneB" / "sub" / "table.csv").unlink()
    assert _run(ref, other) == 1
    assert "FAIL sceneB/sub/table.csv: missing in B" in capsys.readouterr().out


def test_changed_row_count_fails(ref, tmp_path, capsys):
    assert _run(ref, _write(tmp_path / "B", rows=ROWS[:-1])) == 1
    assert "row count 4 in A, 3 in B" in capsys.readouterr().out


def test_missing_folder_exits_2(ref, tmp_path):
    r = subprocess.run([sys.executable, str(TOOL), str(ref), str(tmp_path / "nope")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not a folder" in r.stderr
    assert _run(tmp_path / "nope", ref) == 2
