"""Issue 25, item 7: ``bench report RUN.h5|FOLDER -o R.html|R.pdf``. The commands it prints reproduce the
run bit for bit; the page is self-contained and escaped; bad input is one line.
"""

from __future__ import annotations

import base64
import html
import re
import shlex

import h5py
import numpy as np
import pytest
from bench_cli import invoke, one_line
from synth import simulated_style_run

RUN = ("--pressure", "1.7", "--tightening", "0.6", "--duration", "0.3", "--sample-rate", "4096", "--seed", "5")


def _commands(page: str) -> list[str]:
    (pre,) = re.findall(r"<pre>(.*?)</pre>", page, flags=re.DOTALL)
    return html.unescape(pre).splitlines()


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    assert invoke("run", *RUN, "--out", folder / "r.h5").exit_code == 0
    return folder / "r.h5"


def test_a_run_report_holds_settings_instruments_analysis_figures_and_commands(simulated, tmp_path):
    out = tmp_path / "r.html"
    result = invoke("report", simulated, "-o", out)
    assert result.exit_code == 0, result.output
    page = out.read_text()
    for text in ("supply pressure", "bar (absolute)", "1.7", "displacement_probe (NXsensor)", "analyser (NXcollection)",
                 "frequency (1-sigma)", " ± ", "Hz", "seed"):
        assert text in page, text
    images = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(images) == 2 and all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    assert "src='http" not in page and "<script" not in page  # self-contained, nothing to run
    commands = _commands(page)
    assert commands[0].startswith("bench run --pressure 1.7 --tightening 0.6 ") and "--seed 5" in commands[0]
    assert commands[1:] == [f"bench analyze {simulated} --json", f"bench plot {simulated} -o r.png",
                            f"bench runup {simulated} -o r-runup.png", f"bench report {simulated} -o r.html"]


@pytest.mark.parametrize("options", [(), ("--manometer-output", "analogue", "--keep-truth", "none")])
def test_the_reports_run_command_reproduces_the_run_bit_for_bit(simulated, tmp_path, monkeypatch, options):
    if options:
        simulated = tmp_path / "first" / "r.h5"
        assert invoke("run", *RUN, *options, "--out", simulated).exit_code == 0
    out = tmp_path / "r.html"
    assert invoke("report", simulated, "-o", out).exit_code == 0
    line = _commands(out.read_text())[0]
    monkeypatch.chdir(tmp_path)  # the command writes its --out beside the report
    args = shlex.split(line)
    assert args[:2] == ["bench", "run"] and all(o in args for o in options)
    assert invoke(*args[1:]).exit_code == 0
    with h5py.File(simulated) as a, h5py.File(tmp_path / "r.h5") as b:
        names = list(a["entry/channels"])
        assert names == list(b["entry/channels"])
        for name in names:
            np.testing.assert_array_equal(a["entry/channels"][name][()], b["entry/channels"][name][()])


def test_a_pdf_report_has_its_text_pages_and_a_page_per_figure(simulated, tmp_path):
    out = tmp_path / "r.pdf"
    assert invoke("report", simulated, "-o", out).exit_code == 0
    data = out.read_bytes()
    assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    pages = len(re.findall(rb"/Type /Page[^s]", data))
    assert pages >= 3  # the text (one page or more), the quick look, the run-up


def test_a_folder_report_lists_every_file_and_gives_the_sweeps_command(tmp_path):
    sweep = tmp_path / "sweep"
    assert invoke("sweep", "--pressure", "1.6,1.9", "--duration", "0.3", "--sample-rate", "4096", "--executor",
                  "inprocess", "--no-progress", "--out", sweep).exit_code == 0
    (sweep / "stray.h5").write_text("not a run\n")
    out = tmp_path / "s.html"
    result = invoke("report", sweep, "-o", out, "--force")
    assert result.exit_code == 0, result.output
    page = out.read_text()
    assert "3 files: 2 run files, 0 damaged, 1 foreign; a sweep&#x27;s folder" in page
    assert "0000-pressure1.6bar" in page and "stray.h5" in page
    assert _commands(page)[0] == (f"bench sweep --pressure 1.6,1.9 --duration 0.3 --sample-rate 4096 --profile lab "
                                  f"--seed 0 --out {sweep}")
    assert len(re.findall(r"data:image/png;base64,", page)) == 1


def test_a_file_name_is_escaped_in_the_page(tmp_path):
    path = simulated_style_run(tmp_path / "a<b>&c.h5", fs=4096.0, duration_s=1.0, truth=False)
    out = tmp_path / "x.html"
    assert invoke("report", path, "-o", out).exit_code == 0
    page = out.read_text()
    assert "a&lt;b&gt;&amp;c.h5" in page and "<b>&c" not in page
    assert "records no seed and profile" in page


@pytest.mark.parametrize(("make", "args", "code", "says"), [
    (None, ("nope.h5", "-o", "r.html"), 2, "no such file or folder"),
    (None, ("x.h5", "-o", "r.txt"), 2, "must end in .html or .pdf"),
    ("foreign", ("x.h5", "-o", "r.html"), 1, "x.h5: file: not a readable HDF5 file"),
    ("empty-folder", ("d", "-o", "r.html"), 1, "holds no run file"),
    ("exists", ("x.h5", "-o", "r.html"), 2, "use --force"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, monkeypatch, make, args, code, says):
    monkeypatch.chdir(tmp_path)
    if make == "foreign":
        (tmp_path / "x.h5").write_text("text\n")
    elif make == "empty-folder":
        (tmp_path / "d").mkdir()
    elif make == "exists":
        simulated_style_run(tmp_path / "x.h5", fs=4096.0, duration_s=1.0, truth=False)
        (tmp_path / "r.html").write_text("mine\n")
    result = invoke("report", *args)
    assert result.exit_code == code
    assert says in one_line(result)
    if make == "exists":
        assert (tmp_path / "r.html").read_text() == "mine\n"
    else:
        assert not (tmp_path / "r.html").exists()
