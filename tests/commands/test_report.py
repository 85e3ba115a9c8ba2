"""``--report DIR``: the HTML report of a campaign (issue 18), checked in a real headless browser.

The browser is the distribution's Chromium headless shell (Debian: ``chromium-headless-shell``,
which ``.ci/run`` installs), driven by Playwright. Without either, the browser test is skipped
and says why; the page's structure is checked without a browser in any case.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from vismanip.cli import main
from vismanip.viz.report import ReportTable, write_html_report

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")


def _browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def test_report_escapes_text_copies_media_and_names_what_is_missing(tmp_path):
    media = tmp_path / "elsewhere"
    media.mkdir()
    (media / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    (media / "r.json").write_text("{}")
    t = ReportTable("T <1>", ["a", "b"], [["<script>x</script>", 1.23456], [True, None]], failed_rows=frozenset({1}))
    page = write_html_report(tmp_path / "rep", "title & more", meta={"seed": 2}, tables=[t],
                             images=[(media / "plot.png", "a plot")], files=[(media / "r.json", "results")])
    text = page.read_text()
    assert "<script>" not in text and "&lt;script&gt;x&lt;/script&gt;" in text
    assert "title &amp; more" in text and "T &lt;1&gt;" in text
    assert '<td class="num">1.235</td>' in text and '<tr class="fail"><td>yes</td><td></td></tr>' in text
    assert (tmp_path / "rep" / "plot.png").exists() and (tmp_path / "rep" / "r.json").exists()
    with pytest.raises(ValueError, match="row 0 has 1 cells, expected 2"):
        ReportTable("T", ["a", "b"], [["x"]])
    with pytest.raises(ValueError, match="'nowhere.mp4' is not a file"):
        write_html_report(tmp_path / "rep2", "t", videos=[("nowhere.mp4", "v")])


@pytest.fixture(scope="module")
def bench_report(tmp_path_factory):
    """A real campaign's report: ``vismanip bench standard --skill oracle --trials 2 --report``."""
    tmp = tmp_path_factory.mktemp("report")
    argv = ["bench", "standard", "--skill", "oracle", "--trials", "2", "--seed", "2", "--workers", "1", "--quiet",
            "--json", str(tmp / "o.json"), "--report", str(tmp / "rep")]
    assert main(argv) == 0
    return tmp / "rep"


@pytest.mark.sim
def test_bench_report_holds_the_tables_the_video_the_plots_and_the_json(bench_report):
    text = (bench_report / "index.html").read_text()
    for src in re.findall(r'(?:src|href)="([^"]+)"', text):
        assert (bench_report / src).is_file(), src  # every referenced file is in the folder
    assert 'video src="episode.mp4"' in text and 'img src="paths.png"' in text and 'href="o.json"' in text
    assert "Every trial" in text and "success rate" in text
    data = json.loads((bench_report / "o.json").read_text())
    trials_table = text.split("Every trial")[1].split("</table>")[0]
    assert trials_table.count("<tr") == 1 + data["trials"]  # the header and one row a trial


@pytest.mark.sim
def test_the_report_loads_its_images_and_plays_its_video_in_a_real_browser(bench_report, tmp_path):
    browser = _browser()
    if browser is None:
        pytest.skip(f"no Chromium found ({', '.join(BROWSERS)}); .ci/run installs chromium-headless-shell")
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is in the test extras")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=browser, args=["--no-sandbox"])
        try:
            page = b.new_page()
            page.goto((bench_report / "index.html").resolve().as_uri())
            page.wait_for_load_state("load")
            images = page.eval_on_selector_all("img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])")
            assert images and all(done and width > 0 for _, done, width in images), images
            state = page.evaluate("""async () => {
                const v = document.querySelector('video');
                v.muted = true;
                await v.play();
                const t0 = v.currentTime;
                await new Promise(r => setTimeout(r, 1000));
                return {t0: t0, t1: v.currentTime, error: v.error ? v.error.code : null, width: v.videoWidth};
            }""")
            assert state["error"] is None and state["width"] > 0, state
            assert state["t1"] > state["t0"], state  # the video plays: its time advances
            shot = tmp_path / "page.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            b.close()
    from PIL import Image
    import numpy as np

    img = np.asarray(Image.open(shot).convert("L"), float)
    assert img.shape[0] > 1000 and img.std() > 10  # a page with content, not a blank one


@pytest.mark.sim
def test_catch_report_links_its_output_folder_files(tmp_path, capsys):
    argv = ["catch", "--skill", "oracle", "--trials", "1", "--workers", "1", "--quiet", "--out", str(tmp_path / "out"),
            "--report", str(tmp_path / "rep")]
    assert main(argv) == 0
    assert f"report: {(tmp_path / 'rep' / 'index.html').resolve()}" in capsys.readouterr().out
    text = (tmp_path / "rep" / "index.html").read_text()
    assert 'video src="episode.mp4"' in text and 'href="results.json"' in text
    for src in re.findall(r'(?:src|href)="([^"]+)"', text):
        assert (tmp_path / "rep" / src).is_file(), src


@pytest.mark.parametrize("argv, message", [
    (["catch", "--trials", "1", "--report", "{file}/rep"], "--report: cannot create the folder"),
    (["bench", "standard", "--trials", "1", "--report", "{file}/rep"], "--report: cannot create the folder"),
    (["bench", "standard", "--trials", "1", "--video-trial", "1"], "--video-trial/--no-video: only with --report DIR"),
    (["bench", "standard", "--trials", "2", "--video-trial", "2", "--report", "{dir}/r"],
     "--video-trial: expected a trial of this campaign, 0 to 1 (--trials 2), got 2"),
])
def test_report_options_are_checked_before_any_trial(argv, message, tmp_path, capsys):
    (tmp_path / "a-file").write_text("")
    argv = [a.replace("{file}", str(tmp_path / "a-file")).replace("{dir}", str(tmp_path)) for a in argv]
    assert main([*argv, "--out", str(tmp_path / "out")] if argv[0] == "catch" else argv) == 2
    out, err = capsys.readouterr()
    assert f"error: {message}" in err and out == ""
    assert not (tmp_path / "r").exists()
