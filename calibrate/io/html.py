"""Self-contained HTML pages: the shared style, the status banner and the image check.

Every report of calibrate is one file that opens offline: pictures are SVG documents in base64
data: URLs (:mod:`calibrate.io.svg`), the style is inline.

Every report opens with one banner (:func:`status_banner`): the worst of what judged the run (the
fit's verdict, a spec's result, the tracking status), in words and colour, with its reasons. It
is the page's first, largest element, so a reader who reads nothing else reads it. A page whose
status is ``failed`` shows no green anywhere: passing details are drawn in neutral grey there
(:func:`page_start` marks ``<body>``), and the pictures' colours include no green.
"""

from __future__ import annotations

from .text import html_text

#: the statuses a page can have, from the best to the worst ("not judged": a spec criterion or the verdict
#: could not be judged, which exits 4, after ok and suspect, which exit 0)
STATUSES = ("ok", "suspect", "not judged", "failed")
#: a spec's result as a page status
SPEC_STATUS = {"PASS": "ok", "FAIL": "failed", "NOT JUDGED": "not judged"}
#: the banner's colours (background, text) per status
BANNER_COLOURS = {"ok": ("#2e7d32", "#fff"), "suspect": ("#f9a825", "#000"), "not judged": ("#546e7a", "#fff"),
                  "failed": ("#c62828", "#fff")}

#: the style of every report page
CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em} h2{margin-top:1.6em;border-bottom:1px solid #ccc;padding-bottom:.2em}
table{border-collapse:collapse;font-size:.85em;margin:.6em 0} th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
th{background:#f2f2f2} td.l,th.l{text-align:left} .g{color:#888} .warn{background:#fff6e0;border-left:4px solid #e6a700;
padding:.4em .8em;margin:.3em 0} .ok{background:#eaf7ea;border-left:4px solid #3a3;padding:.4em .8em} img{max-width:100%}
.big{font-size:1.3em;font-weight:600} .note{color:#555;font-size:.85em}
.bad{background:#fdecea;border-left:4px solid #c62828;padding:.4em .8em;margin:.3em 0}
.fail{background:#fdecea;border-left:4px solid #c62828;padding:.4em .8em} .nj{background:#f2f2f2;border-left:4px solid #888;
padding:.4em .8em} td.PASS{color:#2e7d32;font-weight:600} td.FAIL{color:#c62828;font-weight:600} td.NJ{color:#666}
table.meta td,table.meta th{text-align:left} .signoff td{height:2.6em;min-width:12em}
.banner{padding:.7em 1em;margin:.4em 0 1em;border-radius:4px;font-size:1.05em}
.banner .headline{font-size:2em;font-weight:700;line-height:1.2;margin:0 0 .2em}
.banner ol{margin:.3em 0 0 1.6em;padding:0} .banner p{margin:.2em 0}
body.page-failed .ok{background:#f2f2f2;border-left-color:#888} body.page-failed td.PASS{color:#444}
td.flag-failed{background:#fdecea;color:#b71c1c;font-weight:700} td.flag-suspect{background:#fff6e0;font-weight:700}
.keyfig{font-size:1.1em;margin:.4em 0} .keyfig.FAIL{color:#c62828;font-weight:600}
@page{size:A4;margin:14mm}
@media print{body{max-width:none;margin:0;padding:0;font-size:9.5pt;color:#000} h1{font-size:15pt} h2{font-size:12pt;
break-after:avoid;page-break-after:avoid} table,img,.signoff,.ok,.fail,.warn,.nj,.banner{break-inside:avoid;
page-break-inside:avoid} img{max-width:100%} .ok,.fail,.warn,.nj,.banner,td.flag-failed,td.flag-suspect{
-webkit-print-color-adjust:exact;print-color-adjust:exact}
.signoff{break-before:auto} .noprint{display:none}}
""" + "".join(f".banner.s-{status.replace(' ', '-')}{{background:{back};color:{text}}}"
              for status, (back, text) in BANNER_COLOURS.items()) + "\n"

#: marks on <body> how many images decoded, for the browser test
CHECK_IMAGES = """
<script>
window.addEventListener('load', function () {
  var images = document.images, ok = 0;
  for (var i = 0; i < images.length; i++) { if (images[i].complete && images[i].naturalWidth > 0) ok++; }
  document.body.setAttribute('data-images', images.length);
  document.body.setAttribute('data-images-ok', ok);
});
</script>
"""


def worst(*statuses) -> str:
    """The worst of page statuses (:data:`STATUSES`; None counts as not judged)."""
    return max((status or "not judged" for status in statuses), key=STATUSES.index)


def page_start(title: str, status: str, css: str = "") -> str:
    """The page up to and with ``<body>``, which carries the page's status (a failed page shows no green);
    ``css``: the page's own style rules after the shared ones."""
    css_status = status.replace(" ", "-")
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html_text(title)}</title>"
            f"<style>{CSS}{css}</style></head><body class='page-{css_status}' data-status='{html_text(status)}'>")


_HEADLINE = {"ok": "OK", "suspect": "SUSPECT", "not judged": "NOT JUDGED", "failed": "FAILED"}


def status_banner(status: str, summary: str, lines=(), reasons=()) -> str:
    """The page's first element: ``status`` in capitals with ``summary`` (HTML, already escaped), then
    ``lines`` (HTML) and ``reasons`` (plain text, escaped here) as a list."""
    items = "".join(f"<li>{html_text(reason)}</li>" for reason in reasons)
    body = "".join(f"<p>{line}</p>" for line in lines)
    return (f"<div class='banner s-{status.replace(' ', '-')}' id='status' data-status='{html_text(status)}' "
            f"role='status'><p class='headline'>{_HEADLINE[status]}: {summary}</p>{body}"
            f"{'<ol>' + items + '</ol>' if items else ''}</div>")
