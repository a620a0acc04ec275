"""The built page in a real headless Chromium: loads cleanly, shows the submitted numbers, hostile names as text.

Needs Debian's ``chromium`` and ``chromium-driver`` (``apt-get install chromium chromium-driver``).
Without them this test fails (it is never skipped), so CI cannot pass without running it.
"""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
from pathlib import Path

import pytest

from langgoal_envs.evaluation import Protocol, board, evaluate, site, submission

pytestmark = pytest.mark.browser

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
SMALL = Protocol(episodes_per_split={"kgw": 20, "doom": 6})
HOSTILE = '<img src=x onerror=alert(1)><script>alert(2)</script>'


def _require_chromium():
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).exists()]
    if missing or shutil.which("chromium") is None:
        pytest.fail(f"headless Chromium is required for the leaderboard page test ({', '.join(missing) or 'chromium'} missing): "
                    "run `apt-get update && apt-get install -y chromium chromium-driver`")


@pytest.fixture()
def served(tmp_path):
    root = tmp_path / "lb"
    meta = {"authors": ["T"], "training_frames": 5, "advice_budget": 0.1, "encoder": "gru"}
    for name, agent, seeds in (("random", "random", (0,)), (HOSTILE, "oracle", (0, 1))):
        runs = {s: evaluate(agent, "kgw", progress=False, protocol=SMALL, training_seed=s) for s in seeds}
        data = submission.build(dict(meta, agent=name, url="https://example.org/x?a=1&b=2"), runs,
                                learning_curves={"LangGoal/KGW-Compose-v0": {s: [(0, 0.0), (500, 0.4), (1000, 0.9)] for s in seeds}},
                                protocol=SMALL)
        submission.write(root / "submissions" / f"{site.slug(name)}.json", data, protocol=SMALL)
    # random verified, the (better-scoring) hostile oracle not: the page ranks them in separate groups
    problems, record = board.verify(root / "submissions" / "random.json", "random", root, protocol=SMALL, progress=False)
    assert problems == [] and record is not None
    site.build(root, SMALL)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield root, f"http://127.0.0.1:{server.server_address[1]}/index.html"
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


def test_page_in_chromium(served, browser):
    from selenium.common.exceptions import NoAlertPresentException
    from selenium.webdriver.common.by import By

    root, url = served
    browser.get(url)
    assert browser.title == "LangGoal leaderboard"
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == [], errors
    with pytest.raises(NoAlertPresentException):
        browser.switch_to.alert.text  # noqa: B018  (no injected alert ran)

    # Every picture loaded.
    images = browser.find_elements(By.TAG_NAME, "img")
    assert len(images) == 3 + 1  # a CSR picture per env, one learning-curve picture
    assert all(browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", i) for i in images)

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
    # No element came from a submission's markup.
    assert browser.find_elements(By.CSS_SELECTOR, "table img, table script, script") == []
    link = browser.find_element(By.CSS_SELECTOR, "td.agent a")
    assert link.get_attribute("href") == "https://example.org/x?a=1&b=2"
