"""Screenshots of each viewing test's pages (docs/viewing/): for each test.json given, the start
page and a trial once it has played through (answers open), and for the intelligibility test the
second question, in headless Chromium through the real server.

  python tests/bench/viewing_screens.py docs/viewing ab=exp/abtest/test.json mos=exp/mos/test.json \
      intelligibility=exp/intelligibility/test.json"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as EC
from selenium.webdriver.support.ui import WebDriverWait

from vsynth.abtest.simulate import Server, browser_available, chromium


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    why = browser_available()
    if why:
        print(f"viewing_screens: {why}", file=sys.stderr)
        return 1
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="viewing_screens_"))
    driver = chromium(width=1000, height=1000)
    try:
        for item in sys.argv[2:]:
            mode, _, path = item.partition("=")
            args = ["--pairs", "3"] + (["--attention", "1"] if mode == "ab" else [])
            with Server(path, tmp / f"{mode}.sqlite", args, log=tmp / f"{mode}.log") as srv:
                wait = WebDriverWait(driver, 60)
                driver.delete_all_cookies()
                driver.get(srv.url + "/")
                driver.save_screenshot(str(out / f"{mode}_start.png"))
                driver.find_element(By.ID, "start").click()
                wait.until(EC.element_to_be_clickable((By.ID, "play"))).click()
                first = {"ab": "vote-left", "mos": "rate-5", "intelligibility": "letter-A"}[mode]
                wait.until(EC.element_to_be_clickable((By.ID, first)))
                driver.save_screenshot(str(out / f"{mode}_trial.png"))
                if mode == "intelligibility":
                    driver.find_element(By.ID, "letter-B").click()
                    wait.until(EC.element_to_be_clickable((By.ID, "digit-3")))
                    driver.save_screenshot(str(out / f"{mode}_digit.png"))
            print(f"viewing_screens: {mode}: {out}/{mode}_*.png")
    finally:
        driver.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
