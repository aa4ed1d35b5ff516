"""
Headless Chromium (Debian's ``chromium``) for the tests: what a page looks like in a browser.

:func:`check_page` loads a page with a small inline script that, once the page has loaded, writes
what rendered into the DOM (every image's natural size, every table's rows and height), and reads
it back with ``--dump-dom``; :func:`screenshot` takes a PNG of the page. Chromium runs with its
profile, cache and temporary files under the caller's directory (a pytest temporary directory with
a short path: Chromium's socket path there must stay under 108 characters), so it leaves nothing
in the home or the temp directory, and loads only ``file://`` pages: no network.
"""
import html
import json
import os
from pathlib import Path
import re
import shutil
import subprocess

import pytest

#: How long one Chromium run may take (s, wall).
TIMEOUT_S = 120
#: How long Chromium lets the page's own timers run before it dumps or shoots (ms, virtual time).
VIRTUAL_TIME_MS = 5000
_PROBE = """<script>
window.addEventListener('load', function () {
  var images = Array.prototype.map.call(document.images, function (img) {
    return {src: img.getAttribute('src'), complete: img.complete, width: img.naturalWidth,
            height: img.naturalHeight};
  });
  var tables = Array.prototype.map.call(document.querySelectorAll('table'), function (table) {
    return {rows: table.rows.length, cells: table.querySelectorAll('td').length,
            height: table.getBoundingClientRect().height};
  });
  var out = document.createElement('pre');
  out.id = 'browser-check';
  var height = document.documentElement.scrollHeight;
  out.textContent = JSON.stringify({images: images, tables: tables, height: height});
  document.body.appendChild(out);
});
</script>"""
_RESULT = re.compile(r'<pre id="browser-check">(.*?)</pre>', re.S)


def chromium():
    """
    Return the chromium executable.

    The test is skipped without one, except under CI (.ci/run installs it): a failure there.
    """
    path = shutil.which('chromium')
    if path is None:
        if os.environ.get('CI'):
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    return path


def _run(work_dir, *args):
    """Run headless Chromium with ``args``; return its stdout."""
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, 'HOME': str(work_dir), 'TMPDIR': str(work_dir),
           'XDG_CONFIG_HOME': str(work_dir / 'config'), 'XDG_CACHE_HOME': str(work_dir / 'cache')}
    command = [chromium(), '--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
               '--disable-breakpad', '--disable-extensions', '--allow-file-access-from-files',
               f'--user-data-dir={work_dir / "profile"}',
               f'--virtual-time-budget={VIRTUAL_TIME_MS}', *args]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                          check=False)
    assert done.returncode == 0, f'chromium exited with {done.returncode}:\n{done.stderr[-2000:]}'
    return done.stdout


def check_page(page, work_dir):
    """
    Return what rendered of the HTML file ``page``: ``{'images': [...], 'tables': [...]}``.

    Each image has ``src``, ``complete``, ``width`` and ``height`` (natural, px: 0 if it did not
    load); each table ``rows``, ``cells`` (td) and ``height`` (px); ``height`` is the page's (px).
    The page is loaded as a copy in ``work_dir`` with the probe script and a ``<base>`` at the
    page's own directory, so that its relative image paths resolve as they do for the page itself.
    """
    page = Path(page).resolve()
    text = page.read_text(encoding='utf-8')
    base = f'<base href="{page.parent.as_uri()}/">'
    text = text.replace('<head>', f'<head>{base}', 1).replace('</body>', f'{_PROBE}</body>', 1)
    probe = Path(work_dir) / 'probe.html'
    Path(work_dir).mkdir(parents=True, exist_ok=True)
    probe.write_text(text, encoding='utf-8')
    dom = _run(work_dir, '--dump-dom', probe.as_uri())
    found = _RESULT.search(dom)
    assert found, f'the probe did not run in {page}; chromium gave:\n{dom[:2000]}'
    return json.loads(html.unescape(found.group(1)))


def screenshot(page, png, work_dir, width_px=1280, height_px=3200):
    """Write a PNG of the top ``width_px`` x ``height_px`` of the HTML file ``page`` to ``png``."""
    _run(work_dir, '--hide-scrollbars', f'--window-size={width_px},{height_px}',
         f'--screenshot={Path(png).resolve()}', Path(page).resolve().as_uri())
    return Path(png)
