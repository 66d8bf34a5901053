"""``warpballoon reference``: its keys are listed, and an --out it cannot write is refused in one line."""

import pytest

from warpballoon.cli import REFERENCES, main


def _blocks(text: str) -> dict[str, list[str]]:
    """{case: its parameter lines} of a listing whose case blocks start with ``case: ...``."""
    blocks, case = {}, None
    for line in text.splitlines():
        head = line.split(":", 1)[0]
        if head in REFERENCES:
            case = head
            blocks[case] = []
        elif case and line.startswith("    "):
            blocks[case].append(line.split())
        else:
            case = None
    return blocks


def test_reference_help_and_list_show_each_cases_keys_defaults_and_units(capsys):
    with pytest.raises(SystemExit) as e:
        main(["reference", "--help"])
    assert e.value.code == 0
    shown = {"help": _blocks(capsys.readouterr().out)}
    assert main(["list"]) == 0
    shown["list"] = _blocks(capsys.readouterr().out)
    for where, blocks in shown.items():
        assert set(blocks) == set(REFERENCES), where
        for case, params in REFERENCES.items():
            rows = {row[0]: row for row in blocks[case]}
            assert set(rows) == {p.name for p in params}, (where, case)
            for p in params:
                default = ",".join(map(str, p.default)) if isinstance(p.default, tuple) else str(p.default)
                assert rows[p.name][1:3] == ["=", default] and f"[{p.unit}]" in rows[p.name], (where, case, p.name)


def test_reference_out_that_cannot_be_written_is_refused_in_one_line(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    target = afile / "sub" / "sphere.csv"
    assert main(["reference", "sphere", "--set", "points=5", "--out", str(target)]) == 2
    assert capsys.readouterr().err.splitlines() == [f"error: --out {target}: cannot write it (Not a directory)"]
    assert afile.read_text() == "mine" and sorted(tmp_path.iterdir()) == [afile]
