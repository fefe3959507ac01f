"""`fastarm reproduce all`: one report.md and a self-contained report.html."""

import base64
import re
import subprocess
import sys
from pathlib import Path

FASTARM = Path(sys.executable).parent / "fastarm"


def test_reproduce_all_writes_markdown_and_self_contained_html(tmp_path):
    result = subprocess.run([str(FASTARM), "reproduce", "all", "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr
    markdown = (tmp_path / "report.md").read_text()
    linked = re.findall(r"\]\(([^)]+\.png)\)", markdown)
    assert linked and all((tmp_path / name).exists() for name in linked)
    page = (tmp_path / "report.html").read_text()
    assert "<table>" in page and 'src="fivebar/' not in page
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == len(linked)
    assert all(base64.b64decode(image)[:4] == b"\x89PNG" for image in images)
