"""The reports as a browser shows them: the arm, hand and track reports of an ok, a suspect and a failed run.

Each page is opened in headless Chromium twice: once with a measuring script added (what is the
page's first element, how large is its text against the rest, which elements are painted green),
once as a screenshot of the whole page (the colour of the top band, green pixels anywhere). The
verdict (and the spec's result, when there is one) must be the first and most prominent element,
coloured by the worst of the two, and a failed page must show no green at all.

The runs are real and small: simulated arm and hand sessions (one with a joint off its home during
another sweep: suspect; one of a hand whose little finger's last phalanx is 7 mm: suspect), the
thesis method on samples/hand (failed on the thumb), a spec the held-out TCP error fails, the
tracker with a marker noise below the trial's (suspect) and with a failed calibration (failed). One
arm page has its verdict edited to failed under a passing spec, as calibration.json could hold it.
"""

from __future__ import annotations

import html
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO
from support import CHROMIUM_FLAGS, simulated

from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import calibrate_arm
from calibrate.observe.track_outputs import track_status
from cli import main

CASES = ("arm ok", "arm suspect", "arm failed", "arm failed verdict, spec PASS", "hand ok", "hand suspect",
         "hand failed", "track ok", "track suspect", "track failed")

#: added to a copy of each page: the layout and the painted colours, written onto <body> once loaded
MEASURE = """
<script>
window.addEventListener('load', function () {
  function rgb(value) {
    var m = value.match(/rgba?\\(([\\d.]+), ([\\d.]+), ([\\d.]+)(?:, ([\\d.]+))?\\)/);
    return m ? [+m[1], +m[2], +m[3], m[4] === undefined ? 1 : +m[4]] : null;
  }
  function green(c) { return c && c[3] > 0.1 && c[1] - Math.max(c[0], c[2]) > 40; }
  var banner = document.getElementById('status'), all = document.body.getElementsByTagName('*');
  var inside = 0, outside = 0, top = 1e9, greens = [];
  for (var i = 0; i < all.length; i++) {
    var el = all[i], style = getComputedStyle(el), rect = el.getBoundingClientRect();
    if (el.tagName === 'SCRIPT' || rect.width === 0 || rect.height === 0) continue;
    var text = Array.prototype.some.call(el.childNodes,
                                         function (n) { return n.nodeType === 3 && n.textContent.trim(); });
    var mine = banner !== null && banner.contains(el), size = parseFloat(style.fontSize);
    if (text) { if (mine) inside = Math.max(inside, size); else outside = Math.max(outside, size); }
    if (!mine) top = Math.min(top, rect.top);
    var painted = [['background', style.backgroundColor]];
    if (text) painted.push(['color', style.color]);
    ['Left', 'Top', 'Right', 'Bottom'].forEach(function (side) {
      if (parseFloat(style['border' + side + 'Width']) > 0 && style['border' + side + 'Style'] !== 'none')
        painted.push(['border-' + side, style['border' + side + 'Color']]);
    });
    painted.forEach(function (p) { if (green(rgb(p[1]))) greens.push(el.tagName + '.' + el.className + ' ' + p[0]); });
  }
  var r = banner ? banner.getBoundingClientRect() : null;
  window.parent.postMessage(JSON.stringify({case: document.documentElement.getAttribute('data-case'),
    first: document.body.firstElementChild.id, status: banner && banner.getAttribute('data-status'),
    banner: r && [r.left, r.top, r.width, r.height], body_width: document.body.clientWidth,
    inside: inside, outside: outside, top_other: top, greens: greens,
    height: document.documentElement.scrollHeight}), '*');
});
</script>
"""
#: the page holding every measured page in a 1280 px wide frame: it collects their measurements on its <body>
HARNESS = """<!DOCTYPE html><html><head><meta charset='utf-8'></head><body style='margin:0'>
<script>
var found = {};
window.addEventListener('message', function (event) {
  var m = JSON.parse(event.data); found[m.case] = m;
  document.body.setAttribute('data-measure', JSON.stringify(found));
});
</script>FRAMES</body></html>"""


def _chromium():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    return chromium


def _ok(result, codes=(0,)):
    assert result.exit_code in codes, result.output
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{case: (report.html, the status its documents give)} for every case of CASES."""
    root = tmp_path_factory.mktemp("screens")
    runner = CliRunner()
    pages = {}
    # arm: a clean simulated session; the same with joint 2 off its home during the sweep of joint 4
    sim, session = simulated(root / "arm", "melfa_rv2a", seed=2, noise=0.5e-3, frames=200, validation_poses=8)
    ok = write_arm_outputs(calibrate_arm(session, captures=sim.captures), root / "arm-ok")
    off, session = simulated(root / "arm-off", "melfa_rv2a", seed=2, noise=0.5e-3, frames=200, validation_poses=8,
                             off_home=((3, 1, math.radians(0.2)),))
    suspect = write_arm_outputs(calibrate_arm(session, captures=off.captures), root / "arm-suspect")
    document = json.loads((ok / "calibration.json").read_text())
    assert document["verdict"]["status"] == "ok"
    assert json.loads((suspect / "calibration.json").read_text())["verdict"]["status"] == "suspect"
    pages["arm ok"], pages["arm suspect"] = (ok / "report.html", "ok"), (suspect / "report.html", "suspect")
    # the ok calibration against a spec its held-out TCP error fails (the verdict stays ok)
    failed = root / "arm-failed"
    shutil.copytree(ok, failed)
    rms_mm = document["validation"]["calibrated"]["rms_m"] * 1e3
    (root / "tight.toml").write_text(f'name = "tight"\ntcp_rms_mm = {rms_mm / 2}\n')
    _ok(runner.invoke(main, ["report", str(failed), "--spec", str(root / "tight.toml"), "--quiet"]), (3,))
    pages["arm failed"] = (failed / "report.html", "failed")
    # a failed verdict under a spec that passes: still a failed page, its PASS not green
    edited = root / "arm-failed-verdict"
    shutil.copytree(ok, edited)
    document["verdict"] = {"status": "failed", "reasons": ["edited: the fit's verdict set to failed"]}
    (edited / "calibration.json").write_text(json.dumps(document))
    (root / "loose.toml").write_text(f"tcp_rms_mm = {rms_mm * 2}\n")
    _ok(runner.invoke(main, ["report", str(edited), "--spec", str(root / "loose.toml"), "--quiet"]), (0, 1, 3))
    assert json.loads((edited / "report.json").read_text())["spec"]["result"] == "PASS"
    pages["arm failed verdict, spec PASS"] = (edited / "report.html", "failed")
    # hand: a simulated session (ok); a hand whose little finger ends in a 7 mm phalanx (suspect); the thesis
    # method on samples/hand (failed: the thumb's a3 cannot be a phalanx)
    # joints flexing out of step: 600 frames of cycles leave a finger's a3/a4 loose, which is suspect (issue 28)
    simulate = ["simulate", "hand", "--seed", "3", "--frames", "600", "--motion", "together"]
    _ok(runner.invoke(main, [*simulate, "-o", str(root / "hand-session")]))
    text = (REPO / "robots" / "hand_default.toml").read_text()
    little = text.index("[fingers.little]")
    short = text[:little] + re.sub(r"a_mm = \[[^\]]*\]", "a_mm = [34.0, 19.0, 7.0]", text[little:], count=1)
    (root / "short.toml").write_text(short)
    _ok(runner.invoke(main, [*simulate, "--hand", str(root / "short.toml"), "-o", str(root / "short-session")]))
    for case, arguments in (("hand ok", [str(root / "hand-session")]), ("hand suspect", [str(root / "short-session")]),
                            ("hand failed", [str(REPO / "samples" / "hand"), "--method", "thesis"])):
        out = root / case.replace(" ", "-")
        _ok(runner.invoke(main, ["hand", *arguments, "-o", str(out), "--quiet"]), (0, 1, 3))
        pages[case] = (out / "report.html", json.loads((out / "hand.json").read_text())["verdict"]["status"])
    # track: the ok hand through a simulated trial (ok), with a marker noise half the trial's (suspect: the
    # innovations exceed what the filter expects); the failed calibration of samples/hand through its trial
    for session_dir, trial in ((root / "hand-session", root / "trial"), (REPO / "samples" / "hand", root / "trial-s")):
        _ok(runner.invoke(main, ["simulate", "trial", str(session_dir), "-o", str(trial), "--duration", "4",
                                 "--occlusion", "m1m3", "--seed", "2"]))
    for case, arguments in (("track ok", [str(root / "hand-ok"), str(root / "trial" / "trial.c3d")]),
                            ("track suspect", [str(root / "hand-ok"), str(root / "trial" / "trial.c3d"),
                                               "--noise-mm", "0.15"]),
                            ("track failed", [str(root / "hand-failed"), str(root / "trial-s" / "trial.c3d")])):
        out = root / case.replace(" ", "-")
        _ok(runner.invoke(main, ["track", *arguments, "-o", str(out), "--quiet"]), (0, 3))   # 3: not acceptable
        pages[case] = (out / "report.html", track_status(json.loads((out / "track.json").read_text()))[0])
    return pages


def test_the_runs_cover_ok_suspect_and_failed_for_every_report(runs):
    for report in ("arm", "hand", "track"):
        assert [runs[f"{report} {status}"][1] for status in ("ok", "suspect", "failed")] == ["ok", "suspect", "failed"]


def test_the_hand_report_flags_the_values_its_failed_verdicts_reasons_name(runs):
    """samples/hand with the thesis method: 'thumb: a3 = 2.7 mm cannot be a phalanx' marks that cell."""
    path, _ = runs["hand failed"]
    page = path.read_text()
    document = json.loads((path.parent / "hand.json").read_text())
    named = [(m[1], int(m[2])) for m in (re.match(r"finger '([^']*)': a([234]) = .* cannot be a phalanx", r)
                                          for r in document["verdict"]["reasons"]) if m]
    assert ("thumb", 3) in named
    table = page[page.index("Kinematic parameters (Table 3.2)"):page.index("Finger base frames")]
    for finger in document["fingers"]:
        row = re.search(rf"<tr><td class='l'>{finger}</td>(.*?)</tr>", table)[1]
        cells = re.findall(r"<td([^>]*)>", row)[:3]
        for k, attributes in enumerate(cells, start=2):
            assert ("data-flag='failed'" in attributes) == ((finger, k) in named), (finger, k, attributes)
    value = document["thumb"]["dh"]["values"][1]
    assert re.search(rf"data-flag='failed'>{value:.2f} ", table)


def _frames(pages, heights, left_to_right=False) -> str:
    """iframes of 1280 px width, one per page (the height each is given), in a column or side by side."""
    frames, offset = [], 0
    for page, height in zip(pages, heights):
        x, y = (offset, 0) if left_to_right else (0, offset)
        frames.append(f"<iframe src='{page.as_uri()}' scrolling='no' style='position:absolute;left:{x}px;top:{y}px;"
                      f"width:1280px;height:{height}px;border:0'></iframe>")
        offset += 1280 if left_to_right else height
    return "".join(frames)


def _run_chromium(chromium, tmp_path, *arguments) -> str:
    common = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=20000",
              "--hide-scrollbars"]
    return subprocess.run([*common, *arguments], capture_output=True, text=True, timeout=180).stdout


@pytest.fixture(scope="module")
def measured(runs, tmp_path_factory):
    """{case: what the measuring script found}, all pages measured in one browser run."""
    chromium = _chromium()
    folder = tmp_path_factory.mktemp("measured")
    copies = []
    for k, case in enumerate(CASES):
        copy = folder / f"{k}.html"
        text = runs[case][0].read_text().replace("<html lang='en'>", f"<html lang='en' data-case='{case}'>", 1)
        copy.write_text(text.replace("</body>", MEASURE + "</body>"))
        copies.append(copy)
    harness = folder / "harness.html"
    harness.write_text(HARNESS.replace("FRAMES", _frames(copies, [900] * len(copies))))
    dom = _run_chromium(chromium, folder, "--window-size=1280,900", "--dump-dom", harness.as_uri())
    found = re.search(r'data-measure="([^"]*)"', dom)
    assert found, "the measuring script did not run"
    result = json.loads(html.unescape(found[1]))
    assert sorted(result) == sorted(CASES), sorted(result)
    return result


@pytest.fixture(scope="module")
def screens(runs, measured, tmp_path_factory):
    """{case: the screenshot's pixels (H, 1280, 3)}: failed pages whole, the others down to below their banner.

    Two browser runs: each shows its pages side by side in frames 1280 px wide."""
    from PIL import Image

    chromium = _chromium()
    folder = tmp_path_factory.mktemp("screens")
    pixels = {}
    for group, whole in (("failed", True), ("others", False)):
        cases = [case for case in CASES if (runs[case][1] == "failed") == whole]
        heights = [min(int(measured[c]["height"]) + 20, 9000) if whole else
                   int(sum(measured[c]["banner"][1::2])) + 40 for c in cases]
        harness = folder / f"{group}.html"
        harness.write_text(f"<!DOCTYPE html><html><body style='margin:0'>"
                           f"{_frames([runs[c][0] for c in cases], heights, left_to_right=True)}</body></html>")
        shot = folder / f"{group}.png"
        _run_chromium(chromium, folder, f"--window-size={1280 * len(cases)},{max(heights)}", f"--screenshot={shot}",
                      harness.as_uri())
        picture = np.asarray(Image.open(shot).convert("RGB"))
        for k, (case, height) in enumerate(zip(cases, heights)):
            pixels[case] = picture[:height, 1280 * k:1280 * (k + 1)].astype(np.int16)
    return pixels


def _green(pixels: np.ndarray) -> np.ndarray:
    """Pixels a reader sees as green: the green channel well above both others."""
    return pixels[..., 1] - np.maximum(pixels[..., 0], pixels[..., 2]) > 40


def _colour_family(pixels: np.ndarray) -> str:
    """The colour most of ``pixels`` (N, 3) share: red, amber, green, grey or other."""
    r, g, b = np.median(pixels, axis=0)
    if g - max(r, b) > 40:
        return "green"
    if r > 150 and g < 100 and b < 100:
        return "red"
    if r > 200 and 120 < g < 220 and b < 90:
        return "amber"
    if max(r, g, b) - min(r, g, b) < 60 and max(r, g, b) < 140:
        return "grey"
    return "other"


EXPECTED_FAMILY = {"ok": "green", "suspect": "amber", "not judged": "grey", "failed": "red"}


@pytest.mark.parametrize("case", CASES)
def test_the_status_heads_the_page_in_its_colour_and_a_failed_page_has_no_green(runs, measured, screens, case):
    status = runs[case][1]
    page = measured[case]
    # first, largest text, full width, coloured by the worst of verdict and spec
    assert page["first"] == "status" and page["status"] == status, page
    left, top, width, height = page["banner"]
    assert top <= page["top_other"] and width >= 0.95 * page["body_width"] - 40, page
    assert page["inside"] > page["outside"], page
    if status == "failed":
        assert page["greens"] == [], page["greens"]
    pixels = screens[case]
    band = pixels[int(top) + 2:int(top + height) - 2, int(left) + 4:int(left + width) - 4].reshape(-1, 3)
    assert _colour_family(band) == EXPECTED_FAMILY[status], (case, np.median(band, axis=0))
    green = _green(pixels)
    if status == "failed":
        assert pixels.shape[0] >= page["height"], "the whole failed page is looked at"
        rows, columns = np.nonzero(green)
        assert not green.any(), f"{green.sum()} green pixels, e.g. at x {columns[:5]}, y {rows[:5]}"
    elif status == "ok":
        assert green[int(top):int(top + height)].mean() > 0.5     # the detector sees the ok banner's green
