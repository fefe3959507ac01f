"""`fastarm reproduce all` (quick): one report.md and a self-contained report.html that headless
Chromium renders with every figure (`make test` installs Chromium when it is missing)."""

import base64
import json
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from fastarm import fivebar_control

FASTARM = Path(sys.executable).parent / "fastarm"
BROWSERS = ("chromium", "chromium-browser")
IMAGES = re.compile(r'src="data:image/png;base64,([^"]+)"')

# Appended to a copy of the page: once the page has loaded, one line per <img> with whether it
# loaded, its decoded size (0 x 0 if it did not decode) and its laid-out width.
RENDER_CHECK = """<script>
window.addEventListener("load", () => {
  const out = document.createElement("pre");
  out.id = "render-check";
  out.textContent = Array.from(document.images, (img) =>
    [img.complete, img.naturalWidth, img.naturalHeight, Math.round(img.getBoundingClientRect().width)].join(" ")
  ).join("\\n");
  document.body.append(out);
});
</script>"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    result = subprocess.run(
        [str(FASTARM), "reproduce", "all", "--quick", "--output-dir", str(folder)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr
    return folder


def test_reproduce_all_writes_markdown_and_self_contained_html(report):
    markdown = (report / "report.md").read_text()
    linked = re.findall(r"\]\(([^)]+\.png)\)", markdown)
    assert linked and all((report / name).exists() for name in linked)
    page = (report / "report.html").read_text()
    assert "<table>" in page and 'src="fivebar/' not in page
    images = IMAGES.findall(page)
    assert len(images) == len(linked)
    assert all(base64.b64decode(image)[:4] == b"\x89PNG" for image in images)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _rendered(folder: Path, page: str) -> list[tuple[str, int, int, int]]:
    """(loaded, width, height, laid-out width) of every <img> of ``page`` in headless Chromium."""
    browser = next((found for name in BROWSERS if (found := shutil.which(name))), None)
    if browser is None:
        pytest.fail("Chromium is not installed: `make test` installs it (apt-get install chromium)")
    check = folder / "render_check.html"
    check.write_text(page.replace("</body>", RENDER_CHECK + "</body>"))
    flags = [
        "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={folder / 'profile'}", "--window-size=1200,3000", "--dump-dom",
    ]  # fmt: skip
    result = subprocess.run([browser, *flags, check.as_uri()], capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="render-check">([^<]*)</pre>', result.stdout)
    assert found, f"the page did not finish loading in Chromium (exit {result.returncode}): {result.stderr[-2000:]}"
    rows = [line.split() for line in found.group(1).splitlines()]
    return [(loaded, int(width), int(height), int(laid_out)) for loaded, width, height, laid_out in rows]


def test_report_html_renders_every_figure_in_headless_chromium(report):
    page = (report / "report.html").read_text()
    sizes = [_png_size(base64.b64decode(image)) for image in IMAGES.findall(page)]
    assert len(sizes) == len(re.findall(r"\]\(([^)]+\.png)\)", (report / "report.md").read_text())) > 0
    rendered = _rendered(report, page)
    assert len(rendered) == len(sizes), rendered
    for index, ((loaded, width, height, laid_out), size) in enumerate(zip(rendered, sizes, strict=True)):
        assert loaded == "true" and (width, height) == size and laid_out > 0, (index, rendered[index], size)


def test_the_render_check_sees_a_figure_that_does_not_decode(report, tmp_path):
    # The same check on a copy of the page whose middle figure is a PNG signature and garbage.
    page = (report / "report.html").read_text()
    images = list(IMAGES.finditer(page))
    broken = len(images) // 2
    start, end = images[broken].span(1)
    garbage = base64.b64encode(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4).decode()
    rendered = _rendered(tmp_path, page[:start] + garbage + page[end:])
    assert len(rendered) == len(images)
    assert [i for i, (_, width, height, _) in enumerate(rendered) if width == 0 or height == 0] == [broken]


def test_sections_sit_one_level_below_the_report_title(tmp_path):
    from fastarm.report import write_report

    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    write_report(tmp_path, ["# First\n\ntext\n\n## Detail\n\n![x](a.png)", "# Second\n"], title="T")
    headings = [line for line in (tmp_path / "report.md").read_text().splitlines() if line.startswith("#")]
    assert headings == ["# T", "## First", "### Detail", "## Second"]


def test_the_report_carries_the_five_bar_control_study(report):
    metrics = json.loads((report / "fivebar_control" / "metrics.json").read_text())
    benchmark = metrics["benchmark"]
    assert sorted(benchmark) == sorted(fivebar_control.CONTROLLERS)
    assert all(sorted(cells) == sorted(fivebar_control.STATE_SOURCES) for cells in benchmark.values())
    # Feedback linearisation on the EKF's jerk meets the 0.3 mrad target and beats the rigid PD
    # on the true state by two orders of magnitude.
    fl = benchmark["feedback-linearization"]["ekf"]
    assert fl["stable_fraction"] == 1.0 and fl["link_rmse_rad"]["mean"] < 3e-4
    assert fl["link_rmse_rad"]["mean"] < 0.01 * benchmark["rigid-pd"]["true"]["link_rmse_rad"]["mean"]
    robust = metrics["robustness"]["feedback-linearization-disturbance"]["ekf"]
    assert robust["stable_fraction"] >= 0.95
    assert "# Five-bar tracking control" in (report / "fivebar_control" / "report.md").read_text()
    # The derivative benchmark covers its grid: 2 trajectories x 3 rates x 4 resolutions x every
    # source but the truth.
    derivatives = metrics["derivatives"]
    assert sorted(derivatives) == ["move", "sine"]
    assert all(sorted(by_rate) == ["1000", "2000", "500"] for by_rate in derivatives.values())
    cells = [
        cell for by_rate in derivatives.values() for by_bits in by_rate.values() for by_source in by_bits.values()
        for cell in by_source.values()
    ]  # fmt: skip
    sources = len(fivebar_control.STATE_SOURCES) - 1
    assert len(cells) == 2 * 3 * 4 * sources and all(cell["failure"] is None for cell in cells)
    # On every other sine, feedback linearisation with the EKF meets its absolute target and
    # beats the filtered differences tenfold.
    assert len(metrics["sines"]) == 9
    for cell in metrics["sines"]:
        rmse = cell["link_rmse_rad"]
        assert rmse["feedback-linearization/ekf"] <= 5e-4, cell
        assert rmse["feedback-linearization/ekf"] <= 0.1 * rmse["feedback-linearization/filtered-differences"], cell
    assert {(c["encoder_bits"], c["bandwidth"]) for c in metrics["pays"]} == {
        (b, w) for b in (12, 14, 16, 18) for w in (5.0, 10.0, 15.0, 30.0)
    }
