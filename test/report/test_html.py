"""
platoon_ros.report.html: what the page says about each number, and the page in a browser.

The browser test opens the report of a recorded run (a bag written from the offline simulator) in
headless Chromium (test/browser.py): every image loaded, every table has rows and a height, and a
screenshot is taken (kept in tmp_path; with PLATOON_REVIEW_DIR set also copied there, for a look).
"""
import os
from pathlib import Path
import re
import shutil
from test.browser import check_page, screenshot
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.cli.main import main
from platoon_ros.cli.report import build_report
from platoon_ros.core.metrics import ERROR_FLOOR_M
from platoon_ros.report.html import write_index
import pytest


@pytest.fixture(scope='module')
def delay_report(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'paper_delay'
    write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', 2.0)
    report, _, _ = build_report(path)
    return report


def _page(report, tmp_path):
    return write_index(report, [], tmp_path).read_text()


def test_a_string_gain_above_one_is_flagged_as_not_string_stable(delay_report, tmp_path):
    followers = {**delay_report['followers'], 'string_gain_l2': [0.9, 1.0045, 1.0, float('nan')]}
    page = _page({**delay_report, 'followers': followers}, tmp_path)
    assert '<td class="unstable">1.0045 &gt; 1</td>' in page
    assert page.count('class="unstable"') == 1
    assert 'In the L2 norm this run is <b>not string stable</b>: followers 3 (1.0045).' in page
    assert f'below {ERROR_FLOOR_M:g} m: rounding' in page


def test_a_string_stable_run_says_so(delay_report, tmp_path):
    followers = {**delay_report['followers'], 'string_gain_peak': [0.9, 1.0, 0.5, 0.99]}
    page = _page({**delay_report, 'followers': followers}, tmp_path)
    assert 'In the peak norm this run is string stable: every gain at most 1.' in page


def test_the_lyapunov_count_and_the_arrivals_are_explained(delay_report, tmp_path):
    page = _page(delay_report, tmp_path)
    followers = delay_report['followers']
    total = sum(followers['lyapunov_bound_violations'])
    history = sum(followers['lyapunov_violations_in_history'])
    assert total >= history == 20 * 5  # theta = 0.2 s: 20 periods of history for each follower
    assert f'Here: {total} samples, {history} of them in t &lt; theta' in page
    assert 'continuous-time, delay-free loop' in page and 'the first theta = 0.2 s' in page
    # 200 sent, 180 arrived, the last 20 (the last theta) still in the relay: none lost.
    link = delay_report['links'][0]
    sent_arrived_missing = (link['controls_sent'], link['controls_received'],
                            link['controls_missing'])
    assert sent_arrived_missing == (200, 180, 0)
    assert re.search(r'<td>link_0_1</td><td>200</td><td>180</td><td>20</td><td>0</td>', page)
    assert '<dt>on their way at the end</dt>' in page


@pytest.mark.slow
def test_the_report_renders_in_a_browser(tmp_path, tmp_path_factory):
    bag = tmp_path / 'bag'
    write_simulated_bag(bag, SCENARIO_DIR / 'paper_delay.yaml', 2.0)
    out = tmp_path / 'report'
    assert main(['report', str(bag), '--plots', str(out)]) == 0
    browser = tmp_path_factory.mktemp('chr')  # short: Chromium's socket path must be
    rendered = check_page(out / 'index.html', browser)
    images = rendered['images']
    assert [image['src'] for image in images] == ['paper_delay_absolute.png',
                                                  'paper_delay_relative.png']
    assert all(image['complete'] and image['width'] > 0 and image['height'] > 0
               for image in images), images
    tables = rendered['tables']
    assert len(tables) == 4  # summary, followers, links, topics
    assert all(table['rows'] > 1 and table['cells'] > 0 and table['height'] > 0
               for table in tables), tables
    png = screenshot(out / 'index.html', tmp_path / 'report.png', browser,
                     height_px=rendered['height'])
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000
    review = os.environ.get('PLATOON_REVIEW_DIR')
    if review:
        Path(review).mkdir(parents=True, exist_ok=True)
        shutil.copy(png, Path(review) / 'report.png')
