#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""The playground page in a real browser: headless Debian Chromium driven by python3-selenium,
against a real bwthumb-server on loopback.

  /usr/bin/python3 tests/browser/playground_test.py --server build/bin/bwthumb-server \
      --corpus ../shared/corpus --out build/browser [--docs docs/playground]

Checks: every control has a label; the page is keyboard operable (Tab reaches the file input and
every control); a corpus model uploaded through the file input renders at 64/128/256/512 px in PNG
and SVG, and every image decodes; changing scale and sizes re-renders (other bytes, other count);
the "copy as curl" command, run with curl, returns the same bytes for every image; an invalid file
shows the problem's title and detail; at 375 px wide nothing overflows; dark mode shows the
inverted previews. Screenshots (desktop, phone, dark, error) go to --out (CI artefacts) and, with
--docs, to that folder. Exit 0 = pass, 1 = fail, 77 = skipped (no chromium/chromedriver/selenium
or no corpus), as CTest's SKIP_RETURN_CODE.
"""
import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

SKIP = 77


def skip(why):
    print(f"SKIP: {why}")
    sys.exit(SKIP)


try:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys
except ImportError:
    skip("python3-selenium is not installed (scripts/install-deps.sh --tests installs it)")


class Failures:
    def __init__(self):
        self.items = []

    def check(self, ok, what):
        print(("ok   " if ok else "FAIL ") + what)
        if not ok:
            self.items.append(what)
        return ok


def start_server(binary):
    p = subprocess.Popen([binary, "--host=127.0.0.1", "--port=0", "--admin_port=-1", "--log_requests=false",
                          "--workers=2"], stderr=subprocess.PIPE, text=True)
    line = p.stderr.readline()
    m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
    if not m:
        p.kill()
        raise SystemExit("server did not start: " + line)
    return p, int(m.group(1))


def browser(width, height, dark=False):
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
              "--disable-background-networking", "--disable-component-update", "--disable-sync",
              "--disable-dev-shm-usage", f"--window-size={width},{height}",
              "--user-data-dir=" + tempfile.mkdtemp(prefix="bwthumb-chromium-")):
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    if dark:
        d.execute_cdp_cmd("Emulation.setEmulatedMedia",
                          {"features": [{"name": "prefers-color-scheme", "value": "dark"}]})
    d.set_page_load_timeout(30)
    return d


def wait(d, predicate, timeout=60.0, what=""):
    end = time.time() + timeout
    while time.time() < end:
        try:
            v = predicate()
            if v:
                return v
        except Exception:
            pass
        time.sleep(0.1)
    raise TimeoutError("timed out waiting for " + what)


def images(d):
    """[(file, sha256, decoded)] of the rendered thumbnails."""
    return d.execute_script(
        "return [...document.querySelectorAll('img.thumb')].map(i => [i.dataset.file, i.dataset.sha256,"
        " i.complete && i.naturalWidth > 0]);")


def choose(d, *paths):
    """Selects `paths` in the file input (chromedriver appends to a `multiple` input: clear it first)."""
    d.execute_script("document.getElementById('model-file').value = '';")
    d.find_element(By.ID, "model-file").send_keys("\n".join(paths))


def renders(d):
    return int(d.execute_script("return Number(document.body.dataset.renders || 0)"))


def multipart_parts(body, content_type):
    m = re.search(r"boundary=([^;\s]+)", content_type)
    if not m:
        return [body]
    delim = b"--" + m.group(1).encode()
    parts = []
    for chunk in body.split(delim)[1:]:
        if chunk.startswith(b"--"):
            break
        head, _, rest = chunk.partition(b"\r\n\r\n")
        fn = re.search(rb'filename="([^"]+)"', head)
        parts.append((fn.group(1).decode() if fn else "", rest[:-2] if rest.endswith(b"\r\n") else rest))
    return parts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--corpus", default="../shared/corpus", help="overridden by $BWTHUMB_CORPUS")
    ap.add_argument("--out", default="build/browser")
    ap.add_argument("--docs", default="")
    a = ap.parse_args()
    a.corpus = os.environ.get("BWTHUMB_CORPUS") or a.corpus
    for tool in ("/usr/bin/chromium", "/usr/bin/chromedriver"):
        if not os.path.exists(tool):
            skip(f"{tool} is missing (scripts/install-deps.sh --tests installs chromium and chromium-driver)")
    model_dir = os.path.join(a.corpus, "valid", "CesiumMilkTruck", "glTF-Binary")
    model = os.path.abspath(os.path.join(model_dir, "CesiumMilkTruck.glb"))
    gltf_dir = os.path.abspath(os.path.join(a.corpus, "valid", "Box", "glTF"))
    if not os.path.exists(model):
        skip(f"no corpus model at {model} (set BWTHUMB_CORPUS)")
    os.makedirs(a.out, exist_ok=True)
    f = Failures()
    srv, port = start_server(a.server)
    base = f"http://127.0.0.1:{port}"
    d = None
    try:
        d = browser(1280, 1000)
        d.get(base + "/")
        f.check(d.title == "bwthumb playground", f"GET / serves the playground (title {d.title!r})")
        unlabelled = d.execute_script(
            "return [...document.querySelectorAll('input, select, textarea')].filter(e => !(e.labels && e.labels.length)"
            " && !e.getAttribute('aria-label')).map(e => e.id || e.outerHTML.slice(0, 60));")
        f.check(not unlabelled, f"every control has a label (unlabelled: {unlabelled})")

        # Keyboard: Tab from the top reaches the file input and then every enabled control in order.
        body = d.find_element(By.TAG_NAME, "body")
        body.click()
        seen = []
        for _ in range(40):
            ActionChains(d).send_keys(Keys.TAB).perform()
            seen.append(d.execute_script("return document.activeElement.id || document.activeElement.tagName"))
        f.check("model-file" in seen, "Tab reaches the model file input")
        for control in ("api-key", "style", "use-scale", "min-feature", "azimuth", "projection", "copy-curl"):
            f.check(control in seen, f"Tab reaches #{control}")

        # Upload through the file input (what the drop zone's label opens).
        choose(d, model)
        wait(d, lambda: len(images(d)) == 8 and all(i[2] for i in images(d)), what="8 decoded images")
        first = {i[0]: i[1] for i in images(d)}
        want = {f"thumbnail-{s}.{e}" for s in (64, 128, 256, 512) for e in ("png", "svg")}
        f.check(set(first) == want, f"64/128/256/512 px in PNG and SVG ({sorted(first)})")
        f.check(all(i[2] for i in images(d)), "every image decodes (naturalWidth > 0)")
        timings = d.find_element(By.ID, "timings").text
        f.check("Server time" in timings and "View: azimuth" in timings, f"timings and view shown ({timings[:80]!r})")
        wait(d, lambda: len(d.find_elements(By.CSS_SELECTOR, "#components tr")) > 0, what="component list")
        f.check(True, "the component list is filled from the layout JSON")
        d.save_screenshot(os.path.join(a.out, "playground-desktop.png"))

        # The curl command reproduces the bytes of every image.
        cmd = d.find_element(By.ID, "curl").get_attribute("value")
        f.check(cmd.startswith("curl ") and "/v1/thumbnails?" in cmd, f"curl command shown ({cmd[:90]!r})")
        tmp = tempfile.mkdtemp(prefix="bwthumb-curl-")
        shutil.copy(model, tmp)
        run = cmd.replace("-o thumbnails.out", "-D headers.txt -o thumbnails.out")
        rc = subprocess.call(run, shell=True, cwd=tmp)
        if f.check(rc == 0, f"the curl command runs (exit {rc})"):
            headers = open(os.path.join(tmp, "headers.txt"), encoding="latin-1").read()
            ctype = (re.search(r"(?im)^content-type:\s*(.+?)\s*$", headers) or [None, ""])[1]
            parts = multipart_parts(open(os.path.join(tmp, "thumbnails.out"), "rb").read(), ctype)
            got = {fn: hashlib.sha256(b).hexdigest() for fn, b in parts}
            f.check(got == first, f"curl returns the same bytes as the page for all {len(first)} images")

        # Scale and sizes re-render.
        n = renders(d)
        d.find_element(By.CSS_SELECTOR, "#sizes input[value='512']").click()
        d.find_element(By.ID, "use-scale").click()
        d.execute_script("const s = document.getElementById('scale'); s.value = '0.2';"
                         "s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change'));")
        wait(d, lambda: renders(d) > n and "scale=0.2" in d.execute_script("return document.body.dataset.query || ''")
             and len(images(d)) == 6 and all(i[2] for i in images(d)), what="re-render with scale 0.2 and 3 sizes")
        second = {i[0]: i[1] for i in images(d)}
        f.check(set(second) == want - {"thumbnail-512.png", "thumbnail-512.svg"}, "unchecking 512 leaves 3 sizes")
        changed = sum(1 for k in second if second[k] != first.get(k))
        f.check(changed >= 1, f"scale 0.2 changes the images ({changed} of {len(second)} differ)")
        f.check("scale=0.2" in d.find_element(By.ID, "curl").get_attribute("value"), "the curl command follows")

        # A .gltf with its buffer (two files chosen together) goes as multipart.
        if os.path.exists(os.path.join(gltf_dir, "Box.gltf")):
            n = renders(d)
            choose(d, os.path.join(gltf_dir, "Box.gltf"), os.path.join(gltf_dir, "Box0.bin"))
            wait(d, lambda: renders(d) > n and all(i[2] for i in images(d)), what="gltf render")
            f.check("-F 'model=@Box.gltf'" in d.find_element(By.ID, "curl").get_attribute("value"),
                    ".gltf + .bin upload as multipart (curl -F)")

        # An invalid file shows the problem's title and detail.
        bad = os.path.join(tmp, "broken.glb")
        with open(bad, "wb") as out:
            out.write(b"glTF\x02\x00\x00\x00 this is not a model")
        choose(d, bad)
        wait(d, lambda: d.find_element(By.ID, "error").is_displayed(), what="error box")
        title = d.find_element(By.ID, "error-title").text
        detail = d.find_element(By.ID, "error-detail").text
        f.check(bool(title) and bool(detail), f"an invalid file shows title and detail ({title!r}: {detail[:60]!r})")
        d.save_screenshot(os.path.join(a.out, "playground-error.png"))
        d.quit()
        d = None

        # Phone width: nothing wider than the viewport; dark mode: inverted previews.
        d = browser(375, 812, dark=True)
        d.get(base + "/playground")
        choose(d, model)
        wait(d, lambda: len(images(d)) == 8 and all(i[2] for i in images(d)), what="phone render")
        overflow = d.execute_script(
            "const e = document.documentElement; let worst = e.scrollWidth - e.clientWidth;"
            "for (const el of document.querySelectorAll('input, select, fieldset, figure, textarea')) {"
            "  const r = el.getBoundingClientRect(); worst = Math.max(worst, Math.ceil(r.right - e.clientWidth)); }"
            "return worst;")
        f.check(overflow <= 0, f"no horizontal overflow at 375 px ({overflow} px)")
        bg = d.execute_script("return getComputedStyle(document.body).backgroundColor")
        f.check(bg in ("rgb(18, 18, 18)",), f"dark mode background ({bg})")
        inverted = d.execute_script("return document.querySelectorAll('img.inverted').length")
        f.check(inverted == 8, f"dark mode shows an inverted preview beside each image ({inverted})")
        d.set_window_size(375, 2400)
        d.save_screenshot(os.path.join(a.out, "playground-phone-dark.png"))
        d.quit()
        d = None

        # With API keys configured: without the key the page shows 401, with it the thumbnails.
        key = "playground-test-key-0123"
        pk = subprocess.Popen([a.server, "--host=127.0.0.1", "--port=0", "--admin_port=-1", "--log_requests=false",
                               "--api_keys=" + key], stderr=subprocess.PIPE, text=True)
        try:
            kport = re.search(r"http://127\.0\.0\.1:(\d+)", pk.stderr.readline()).group(1)
            d = browser(1280, 1000)
            d.get(f"http://127.0.0.1:{kport}/")
            choose(d, model)
            wait(d, lambda: d.find_element(By.ID, "error").is_displayed(), what="401 error")
            f.check("Unauthorized" in d.find_element(By.ID, "error-title").text, "without the key: 401 shown")
            n = renders(d)
            d.find_element(By.ID, "api-key").send_keys(key)
            wait(d, lambda: renders(d) > n and len(images(d)) == 8, what="render with the key")
            f.check("Authorization: Bearer " + key in d.find_element(By.ID, "curl").get_attribute("value"),
                    "with the key: thumbnails, and the curl command carries it")
            d.quit()
            d = None
        finally:
            pk.kill()

        # playground=false turns the page off.
        srv2, port2 = None, None
        p2 = subprocess.Popen([a.server, "--host=127.0.0.1", "--port=0", "--admin_port=-1", "--playground=false"],
                              stderr=subprocess.PIPE, text=True)
        m = re.search(r"http://127\.0\.0\.1:(\d+)", p2.stderr.readline())
        import urllib.request
        import urllib.error
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{m.group(1)}/", timeout=5)
            code = 200
        except urllib.error.HTTPError as e:
            code = e.code
        p2.kill()
        f.check(code == 404, f"playground=false: GET / is 404 ({code})")
    finally:
        if d:
            d.quit()
        srv.kill()
        srv.wait()
    if a.docs:
        os.makedirs(a.docs, exist_ok=True)
        for name in ("playground-desktop.png", "playground-phone-dark.png", "playground-error.png"):
            src = os.path.join(a.out, name)
            if os.path.exists(src):
                shutil.copy(src, os.path.join(a.docs, name))
    print(f"{len(f.items) == 0 and 'PASS' or 'FAIL'}: {len(f.items)} failed check(s); screenshots in {a.out}")
    return 1 if f.items else 0


if __name__ == "__main__":
    sys.exit(main())
