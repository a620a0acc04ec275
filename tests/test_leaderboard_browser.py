"""The built page in a real headless Chromium: loads cleanly, shows the submitted numbers, hostile names as text.

Both a page built here and the committed ``leaderboard/index.html`` are loaded at desktop (1280 px) and
phone (390 px) widths: no script, no console error, every picture loaded, no horizontal overflow of the
page (wide tables scroll inside their own box), text no smaller than 11 px, and the summary table first
in every env section. Screenshots go to the test's tmp_path; with ``LANGGOAL_PAGE_SCREENSHOTS=1`` those
of the committed page go to ``leaderboard/assets/screenshots/`` instead (how the committed ones are made).

Needs Debian's ``chromium`` and ``chromium-driver`` (``apt-get install chromium chromium-driver``).
Without them this test fails (it is never skipped), so CI cannot pass without running it.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import threading
from pathlib import Path

import pytest

from langgoal_envs.evaluation import Protocol, evaluate, submission
from langgoal_envs.leaderboard import board, display, site

REPO = Path(__file__).resolve().parents[1]
WIDTHS = {"desktop": 1280, "phone": 390}

pytestmark = pytest.mark.browser

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
SMALL = Protocol(episodes_per_split={"kgw": 20, "doom": 6})
HOSTILE = '<img src=x onerror=alert(1)><script>alert(2)</script>'


def _require_chromium():
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).exists()]
    if missing or shutil.which("chromium") is None:
        pytest.fail(f"headless Chromium is required for the leaderboard page test ({', '.join(missing) or 'chromium'} missing): "
                    "run `apt-get update && apt-get install -y chromium chromium-driver`")


def _serve(root: Path):
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):  # no request log on the test's output
            pass

    handler = functools.partial(Quiet, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/index.html"


@pytest.fixture()
def served(tmp_path, monkeypatch):
    monkeypatch.setenv("LANGGOAL_BOARD_KEY", "test-only key: signs the records these tests write")  # records count signed
    root = tmp_path / "lb"
    meta = {"authors": ["T"], "training_frames": 1000, "advice_budget": 0.1, "encoder": "gru"}  # where its curves end
    for name, agent, seeds in (("random", "random", (0,)), (HOSTILE, "oracle", (0, 1))):
        runs = {s: evaluate(agent, "kgw", progress=False, protocol=SMALL, training_seed=s) for s in seeds}
        claims = (dict(meta, training_frames=0, advice_budget=None, encoder="none") if agent == "random"  # what verify checks
                  else meta)
        curve = None if agent == "random" else {"LangGoal/KGW-Compose-v0": {s: [(0, 0.0), (500, 0.4), (1000, 0.9)] for s in seeds}}
        data = submission.build(dict(claims, agent=name, url="https://example.org/x?a=1&b=2"), runs,
                                learning_curves=curve, protocol=SMALL)
        submission.write(root / "submissions" / f"{site.slug(name)}.json", data, protocol=SMALL)
    # random verified, the (better-scoring) hostile oracle not: the page ranks them in separate groups
    problems, record = board.verify(root / "submissions" / "random.json", "random", root, protocol=SMALL, progress=False)
    assert problems == [] and record is not None
    site.build(root, SMALL)
    server, url = _serve(root)
    yield root, url
    server.shutdown()
    server.server_close()


@pytest.fixture()
def browser():
    _require_chromium()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--window-size=1280,2000"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


def _check_layout(browser, url: str, shots: Path, name: str, anchor: str | None = None) -> dict[str, int]:
    """Load ``url`` at every width of :data:`WIDTHS`: clean, script-free, no overflow, legible; screenshots; heights."""
    from selenium.webdriver.common.by import By

    heights = {}
    shots.mkdir(parents=True, exist_ok=True)
    for kind, width in WIDTHS.items():
        browser.set_window_size(width, 1800)
        browser.get(url)
        errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
        assert errors == [], (kind, errors)
        assert browser.find_elements(By.CSS_SELECTOR, "script, [style]") == []  # the CSP allows neither
        csp = browser.find_element(By.CSS_SELECTOR, 'meta[http-equiv="Content-Security-Policy"]').get_attribute("content")
        assert "default-src 'none'" in csp and "script-src" not in csp and "unsafe-inline" not in csp
        images = browser.find_elements(By.TAG_NAME, "img")
        assert images and all(browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", i)
                              for i in images)
        # the page never scrolls sideways: only a wide table's own box does
        scroll, client = browser.execute_script(
            "return [document.documentElement.scrollWidth, document.documentElement.clientWidth]")
        assert scroll <= client, f"{kind}: the page is {scroll} px wide in a {client} px window"
        wider = browser.execute_script("""
            const w = document.documentElement.clientWidth, out = [];
            for (const el of document.body.querySelectorAll('*'))
              if (!el.closest('.scroll') && el.getBoundingClientRect().right > w + 1) out.push(el.tagName + '.' + el.className);
            return out;""")
        assert wider == [], (kind, wider)
        smallest = browser.execute_script("""
            let m = 99; for (const el of document.querySelectorAll('td, th, p, figcaption, dd, summary'))
              if (el.offsetParent !== null) m = Math.min(m, parseFloat(getComputedStyle(el).fontSize));
            return m;""")
        assert smallest >= 11, f"{kind}: text as small as {smallest} px"
        for section in browser.find_elements(By.CSS_SELECTOR, "section.env"):
            first = section.find_element(By.TAG_NAME, "table")
            assert "summary" in first.get_attribute("class").split(), section.get_attribute("id")
            assert first.get_attribute("id") == f"summary-{section.get_attribute('id')}"
        heights[kind] = browser.execute_script("return document.documentElement.scrollHeight")
        if anchor:
            browser.execute_script("arguments[0].scrollIntoView()", browser.find_element(By.ID, anchor))
        browser.save_screenshot(str(shots / f"{name}-{kind}-{width}.png"))
    return heights


def test_page_in_chromium(served, browser, tmp_path):
    from selenium.common.exceptions import NoAlertPresentException
    from selenium.webdriver.common.by import By

    root, url = served
    _check_layout(browser, url, tmp_path / "shots", "built")
    assert {p.name for p in (tmp_path / "shots").iterdir()} == {"built-desktop-1280.png", "built-phone-390.png"}
    assert not (REPO / "leaderboard" / "assets" / "screenshots" / "built-desktop-1280.png").exists()
    browser.set_window_size(1280, 2000)
    browser.get(url)
    assert browser.title == "LangGoal leaderboard"
    with pytest.raises(NoAlertPresentException):
        browser.switch_to.alert.text  # noqa: B018  (no injected alert ran)

    # Every picture loaded: a CSR picture per env, the heat maps of KGW-Single and -6Lava (KGW-Compose has 17
    # instructions for 20 episodes: too few for one), the learning curves and sample efficiency of KGW-Compose.
    images = browser.find_elements(By.TAG_NAME, "img")
    assert sorted(i.get_attribute("src").rsplit("/", 1)[1] for i in images) == sorted(
        [f"csr-{site.slug(e)}.png" for e in ("LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0")]
        + ["instructions-kgw-single-v0.png", "instructions-kgw-single-6lava-v0.png", "learning-kgw-compose-v0.png",
           "efficiency-kgw-compose-v0.png"])
    # The split tables are collapsed: hidden until their <details> opens, which takes a click and no script.
    hidden = browser.find_element(By.ID, "board-kgw-single-v0-train")
    assert not hidden.is_displayed()
    for summary in browser.find_elements(By.CSS_SELECTOR, "details.splits > summary"):
        summary.click()
    assert hidden.is_displayed()

    entries = {e.name: e for e in site.load_entries(root, SMALL)}
    hostile = entries[site.slug(HOSTILE)].data
    for env_id in hostile["results"]:
        for split in ("train", "test", "train-syn", "test-syn"):
            table = browser.find_element(By.ID, f"board-{site.slug(env_id)}-{split}")
            rows = table.find_elements(By.CSS_SELECTOR, "tbody tr[data-entry]")
            assert len(rows) == 2
            # verified first, whatever the scores; the other in its own, labelled group
            assert [r.get_attribute("data-entry") for r in rows] == ["random", site.slug(HOSTILE)]
            labels = [g.text for g in table.find_elements(By.CSS_SELECTOR, "tbody tr.group th")]
            assert len(labels) == 2 and labels[0].startswith("Verified") and labels[1].startswith("Not verified")
            assert table.find_element(By.CSS_SELECTOR, "tbody.group-unverified tr[data-entry]").is_displayed()
            by_name = {r.find_element(By.CSS_SELECTOR, "td.agent").text.split("\n")[0].replace("privileged", ""): r for r in rows}
            assert HOSTILE in by_name  # shown as text, exactly as submitted
            for name, entry in ((HOSTILE, hostile), ("random", entries["random"].data)):
                agg = entry["results"][env_id]["splits"][split]["aggregate"]
                row = by_name[name]
                assert row.find_element(By.CSS_SELECTOR, "td.success").text == f"{agg['success_iqm']:.3f}"
                assert row.find_element(By.CSS_SELECTOR, "td.csr").text == f"{agg['csr_area_iqm']:.3f}"
                assert row.find_element(By.CSS_SELECTOR, "td.length").text == f"{agg['mean_length']:.2f}"
            assert [r.find_element(By.CSS_SELECTOR, "td.rank").text for r in rows] == ["1", "1"]  # ranked within each group
        # The summary: every split of an entry in one row, the same numbers, verified first.
        summary = browser.find_element(By.ID, f"summary-{site.slug(env_id)}")
        rows = summary.find_elements(By.CSS_SELECTOR, "tbody tr[data-entry]")
        assert [r.get_attribute("data-entry") for r in rows] == ["random", site.slug(HOSTILE)]
        for row, entry in zip(rows, (entries["random"].data, hostile)):
            for split in ("train", "test", "train-syn", "test-syn"):
                agg = entry["results"][env_id]["splits"][split]["aggregate"]
                cell = row.find_element(By.CSS_SELECTOR, f'td.split[data-split="{split}"]')
                assert cell.text.split("\n")[0] == f"{agg['success_iqm']:.3f}"
            claims = entry["metadata"]
            assert row.find_element(By.CSS_SELECTOR, "td.frames").text == display.frames(claims["training_frames"])
            assert row.find_element(By.CSS_SELECTOR, "td.advice").text == display.advice(claims["advice_budget"])
        # checked claims read upright, the unverified entry's as claims (italics)
        styles = [r.find_element(By.CSS_SELECTOR, "td.frames").value_of_css_property("font-style") for r in rows]
        assert styles == ["normal", "italic"]
    # No element came from a submission's markup.
    assert browser.find_elements(By.CSS_SELECTOR, "table img, table script, script") == []
    link = browser.find_element(By.CSS_SELECTOR, "td.agent a")
    assert link.get_attribute("href") == "https://example.org/x?a=1&b=2"


def test_committed_page_in_chromium(browser, tmp_path):
    """The committed page (as built, not rebuilt here) at both widths; LANGGOAL_PAGE_SCREENSHOTS=1 refreshes its screenshots."""
    root = REPO / "leaderboard"
    shots = root / "assets" / "screenshots" if os.environ.get("LANGGOAL_PAGE_SCREENSHOTS") == "1" else tmp_path
    server, url = _serve(root)
    try:
        heights = _check_layout(browser, url, shots, "leaderboard", anchor="kgw-single-v0")
    finally:
        server.shutdown()
        server.server_close()
    print(f"committed page height: {heights}")  # pytest -s shows it
