"""The HTML report in a real headless browser (Debian's Chromium through Playwright)."""

import os

import pytest

CHROMIUM = os.environ.get("MSKBENCH_CHROMIUM", "/usr/bin/chromium")
pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                reason=f"no Chromium at {CHROMIUM}; .ci/run installs Debian's")


def test_report_renders_without_errors(tmp_path):
    import subprocess
    import sys

    from playwright.sync_api import sync_playwright

    out = tmp_path / "out"
    for _ in range(2):  # two runs: the report then has history and a comparison
        proc = subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "simulate", "--problem", "kick",
                               "--method", "backward_euler", "--step", "0.002,0.005", "--out", str(out)],
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "compare", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr
    report = out / "report.html"
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1366, "height": 768})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
        page.goto(report.as_uri())
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all(
            "img", "els => els.map(e => [e.alt, e.naturalWidth, e.naturalHeight, e.complete])")
        headings = page.eval_on_selector_all("h2", "els => els.map(e => e.textContent)")
        # the first screen (a 1366x768 laptop) holds the verdict and where the headline starts
        verdict = page.eval_on_selector("#verdict + ul", "e => e.getBoundingClientRect().bottom")
        headline = page.eval_on_selector("#headline", "e => e.getBoundingClientRect().top")
        first_screen = page.inner_text("body")[:1500]
        page.screenshot(path=str(tmp_path / "first_screen.png"))
        browser.close()
    assert verdict <= 768 and headline < 768, (verdict, headline)
    assert "Verdict: PASS" in first_screen or "Verdict: FAIL" in first_screen
    assert "no case failed by an error" in first_screen and "references certified" in first_screen
    assert not errors, errors
    assert sizes and all(w > 0 and h > 0 and done for _, w, h, done in sizes), sizes
    assert headings[0].startswith("Verdict") and headings[1].startswith("Headline")
    assert any(h.startswith("Summary") for h in headings)
    assert any(h.startswith("Comparison with run") for h in headings)
    assert any(h.startswith("History") for h in headings)
