"""The HTML report in a real headless browser: tables render and every embedded image decodes.

Slow test: it builds a tiny run and needs Chromium. Where Chromium is missing it tries to install
Debian's package (root with apt-get), and skips with the reason if that is not possible.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest

from letac.experiments.report import write_report
from letac.experiments.runner import RunConfig, run_suite
from letac.experiments.suites import Experiment, Suite
from letac.experiments.trial import run_paper_trial

pytestmark = pytest.mark.slow

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def find_or_install_chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        pytest.skip("Chromium is not installed and cannot be installed here (needs root and apt-get)")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "chromium"]):
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        if done.returncode != 0:
            pytest.skip(f"could not install Chromium: {' '.join(cmd)} failed ({done.stderr.strip()[-200:]})")
    path = shutil.which("chromium")
    if path is None:
        pytest.skip("apt-get installed chromium but it is not on PATH")
    return path


def test_report_renders_in_headless_chromium(tmp_path):
    browser = find_or_install_chromium()
    suite = Suite("tiny", 5, (Experiment("daily", "hold", ("egg",), ("pd", "open-loop"), 1),))
    config = RunConfig("tiny", 1, 5, ("pd", "open-loop"), None, None, "test")
    run_dir = tmp_path / "run"
    results = run_suite(suite, config, run_dir, run_paper_trial, workers=1, progress=False)
    write_report(run_dir, results, {"suite": "tiny", "controllers": ["pd", "open-loop"]})

    page = (run_dir / "report.html").read_text()
    probe = (
        "<script>window.addEventListener('load',()=>{const imgs=[...document.images];"
        "document.title='decoded='+imgs.filter(i=>i.complete&&i.naturalWidth>0).length+"
        "'/'+imgs.length+' tables='+document.querySelectorAll('table').length;});</script>"
    )
    probed = tmp_path / "probed.html"
    probed.write_text(page.replace("</body>", probe + "</body>"))
    profile = tmp_path / "profile"
    dom = subprocess.run(
        [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            "--virtual-time-budget=5000",
            "--dump-dom",
            probed.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert dom.returncode == 0, dom.stderr[-500:]
    match = re.search(r"<title>decoded=(\d+)/(\d+) tables=(\d+)</title>", dom.stdout)
    assert match, "the page's load handler did not run"
    decoded, total, tables = map(int, match.groups())
    assert total >= 3 and decoded == total  # trace figure + two strips, all decoded
    assert tables >= 1
    assert "grip force after stabilisation" in dom.stdout

    shot = tmp_path / "report.png"
    subprocess.run(
        [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            "--window-size=1400,1800",
            f"--screenshot={shot}",
            (run_dir / "report.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    import cv2

    image = cv2.imread(str(shot))
    assert image is not None and image.shape[0] > 500
    assert float(image.std()) > 10.0  # not a blank page
