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


def test_plates_reference_for_all_three_contact_conditions(tmp_path, capsys):
    """Frictionless, stick–slip and no-slip rows; at the same contact angle friction can only
    add plate force (the stuck material holds the balloon wider), and only stick–slip has
    a front."""
    import csv

    last = {}
    for mu in ("0", "0.1", "inf"):
        out = tmp_path / f"plates_{mu}.csv"
        assert main(["reference", "plates", "--set", f"friction={mu}", "--set", "max_contact_angle=0.4",
                     "--set", "points=16", "--out", str(out)]) == 0
        rows = list(csv.DictReader(out.open()))
        assert ("front_radius_m" in rows[0]) == (mu == "0.1")
        last[mu] = {k: float(v) for k, v in rows[-1].items()}
    assert last["0"]["contact_angle_rad"] == last["inf"]["contact_angle_rad"] == pytest.approx(0.4)
    assert last["0"]["plate_force_N"] < last["0.1"]["plate_force_N"] < last["inf"]["plate_force_N"]
    assert last["0.1"]["front_radius_m"] == 0.0  # μ = 0.1 slides all over past 2.8 mm of travel
    capsys.readouterr()
    for bad, match in (("friction=-1", "friction must be >= 0"), ("max_contact_angle=2", "max_contact_angle"),
                       ("material=ogden", "material must be one of")):
        assert main(["reference", "plates", "--set", bad, "--out", str(tmp_path / "bad.csv")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0]
        assert not (tmp_path / "bad.csv").exists()
