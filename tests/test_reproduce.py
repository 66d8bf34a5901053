"""warpballoon reproduce: a study's sweeps run, its claims judged, REPORT.md written."""

import sys
import types

import pytest

from warpballoon import reproduce as rep
from warpballoon.studies import seed002
from warpballoon.studies.plan import Claim, Sweep


def test_a_verdict_must_be_one_of_three():
    with pytest.raises(ValueError, match="verdict must be one of"):
        Claim("Fig. 1", "x", "1", "2", "close enough")


def test_unknown_paper_is_refused():
    with pytest.raises(ValueError, match="unknown paper 'seed003'"):
        rep.study("seed003")


def test_a_study_runs_its_sweeps_and_writes_the_report(tmp_path, monkeypatch):
    seen = {}

    def claims(runs, out):
        seen.update(runs)
        s = runs["sphere/n=2"]
        return [Claim("Fig. 1", "p(λ) as in closed form", "0 %", f"{100 * s['max_pressure_error']:.2f} %",
                      "reproduced" if s["max_pressure_error"] < 0.5 else "differs")]

    fake = types.ModuleType("fake_study")
    fake.plan = lambda quick: [Sweep("sphere", "spherical_balloon", ["n=2"], ["steps=2", "vtu=false"])]
    fake.claims = claims
    monkeypatch.setitem(sys.modules, "fake_study", fake)
    monkeypatch.setitem(rep.STUDIES, "seed002", "fake_study")
    out = tmp_path / "rep"
    result = rep.reproduce("seed002", out, quick=True, workers=1, progress=False)
    assert [c.where for c in result] == ["Fig. 1"] and list(seen) == ["sphere/n=2"]
    assert seen["sphere/n=2"]["status"] == "ok"
    report = (out / "REPORT.md").read_text()
    assert "# Reproduction of seed 002 (quick" in report and "| Fig. 1 | p(λ) as in closed form |" in report
    assert "1 reproduced, 0 differs, 0 not reproducible of 1 items." in report and "sphere " in report


def summary(cases):
    return {"cases": cases, "parameters": {"radius": 0.075}}


def dyn(label, unstable=None, height=0.09):
    return {"label": label, "unstable": unstable, "max_pole_height_m": height}


def test_seed002_verdicts_follow_the_runs():
    qs = summary({"c10_1": {"label": "A", "reference_pole_height_at_max_m": 0.088, "max_pressure_Pa": 9100.0,
                            "reference_max_pressure_Pa": 9094.0, "max_pressure_error": 6e-4, "passed_maximum": False}})
    runaway = {"time_s": 0.55, "pressure_Pa": 8300.0, "pole_height_m": 0.09}
    good = summary({"c10_115590_flow": dyn("stiff"), "c10_115590_pressure_history": dyn("stiff"),
                    "c10_105010_flow": dyn("soft"), "c10_105010_pressure_history": dyn("soft", runaway)})
    found = seed002.claims({"quasi_static/control=volume": qs, "dynamic/control=both": good}, None)
    assert [c.verdict for c in found] == ["differs", "reproduced", "reproduced"]  # the maximum was not passed
    assert "unstable from t = 0.550 s" in found[2].ours
    bad = summary({**good["cases"], "c10_105010_flow": dyn("soft", runaway)})
    found = seed002.claims({"dynamic/control=both": bad}, None)
    assert [c.verdict for c in found] == ["not reproducible", "reproduced", "differs"]


def test_seed000_table2_verdicts_read_the_runs_tables(tmp_path):
    from warpballoon.scenes import load_scene
    from warpballoon.scene import resolve
    from warpballoon.studies import seed000

    folder = tmp_path / "table2" / "gas=isothermal"
    folder.mkdir(parents=True)
    lines = ["plate_displacement_m,friction,l_over_r0,reference_l_over_r0"]
    lines += [f"{d},0,{th + 0.01 if d == 0.0425 else th - 0.1},{th - 0.1}"
              for d, (th, _) in seed000.PAPER_TABLE2.items()]
    (folder / "table2.csv").write_text("\n".join(lines) + "\n")
    p = resolve(load_scene("balloon_between_plates").PARAMETERS, {})
    found = seed000.claims({"table2/gas=isothermal": {"parameters": p}}, tmp_path)
    assert [c.verdict for c in found] == ["differs", "differs", "reproduced", "not reproducible"]
    assert "a fixed gas volume: 2.020" in found[0].ours  # the ODE bound of docs/seed000.md


@pytest.mark.slow
def test_reproduce_seed001_quick_writes_the_report_and_the_papers_figures(tmp_path):
    """``warpballoon reproduce seed001 --quick``: its sweep, its report, Fig. 5 and Fig. 9 from the
    sweep's report, and verdicts that say when one run cannot decide a claim."""
    import subprocess

    out = tmp_path / "seed001"
    r = subprocess.run([sys.executable, "-m", "warpballoon.cli", "reproduce", "seed001", "--quick", "--out", str(out),
                        "--no-progress"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = (out / "REPORT.md").read_text()
    assert "| Fig. 5a, c, e |" in report and "| Fig. 9a |" in report
    assert "one thickness only (--quick)" in report
    assert (out / "continuum" / "fig5_12wrinkles_continuum_average.png").exists()
    assert (out / "continuum" / "fig9_tissue_sets.png").exists()
    assert "report in" in r.stdout


def test_a_folder_with_other_files_or_another_papers_report_is_refused(tmp_path):
    (tmp_path / "mine.txt").write_text("the user's")
    with pytest.raises(ValueError, match=r"holds mine.txt, which no reproduction of seed002 wrote"):
        rep.reproduce("seed002", tmp_path, quick=True, progress=False)
    other = tmp_path / "other"
    other.mkdir()
    (other / "REPORT.md").write_text("# Reproduction of seed 000\n")
    with pytest.raises(ValueError, match="another paper's reproduction"):
        rep.reproduce("seed002", other, quick=True, progress=False)
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        rep.reproduce("seed002", tmp_path / "afile", quick=True, progress=False)
    assert (tmp_path / "mine.txt").read_text() == "the user's" and sorted(p.name for p in other.iterdir()) == ["REPORT.md"]


@pytest.mark.slow
def test_ctrl_c_of_a_reproduction_says_how_to_resume(tmp_path):
    import os
    import signal
    import subprocess
    import time

    out = tmp_path / "rep"
    proc = subprocess.Popen([sys.executable, "-m", "warpballoon.cli", "reproduce", "seed002", "--quick", "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    t0 = time.time()
    while not (out / "quasi_static").exists() and time.time() - t0 < 120:
        time.sleep(0.2)
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert f"interrupted: finished runs are kept in {out}; run the same command again to resume" in stderr
