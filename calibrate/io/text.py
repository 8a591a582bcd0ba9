"""Text that came from files and users, made safe for where it is written.

Joint names, marker labels, channel names and file names reach HTML pages, Markdown tables,
URDF (XML) files, figure labels and one-line messages. Each has its own hazards: markup in
HTML and Markdown, characters XML cannot hold at all, ``$...$`` that matplotlib would read as
mathtext, a newline that splits a message. The functions here are the only escaping the writers
use, so a hostile name is shown as what it is, never interpreted.
"""

from __future__ import annotations

import html
import re
import textwrap

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_LINE_BREAKS = re.compile(r"[\r\n\u2028\u2029]")


def _visible(match: re.Match) -> str:
    return f"\\x{ord(match.group(0)):02x}"


def visible(text) -> str:
    """``text`` with control characters shown as ``\\xNN`` (tab and newline kept)."""
    return _CONTROL.sub(_visible, str(text))


def one_line(text) -> str:
    """``text`` on one line: line breaks become ``\\n``, control characters ``\\xNN``."""
    text = _LINE_BREAKS.sub(lambda m: "\\n" if m.group(0) == "\n" else f"\\u{ord(m.group(0)):04x}", str(text))
    return visible(text).replace("\t", " ")


def html_text(text) -> str:
    """``text`` for HTML element content or a quoted attribute: markup escaped, control characters visible."""
    return html.escape(visible(text), quote=True)


_MARKDOWN_SPECIAL = re.compile(r"([\\`*_\[\]{}#!|~])")


def markdown_text(text) -> str:
    """``text`` for a Markdown table cell or list item: shown literally, never as markup.

    HTML is escaped as entities, Markdown punctuation gets a backslash, line breaks and control
    characters become visible, so a name can neither add HTML nor break the table.
    """
    escaped = html.escape(one_line(text), quote=False)
    return _MARKDOWN_SPECIAL.sub(r"\\\1", escaped)


def markdown_code(text) -> str:
    """``text`` as inline Markdown code whatever backticks it holds."""
    text = one_line(text)
    fence = "`" * (max((len(run) for run in re.findall(r"`+", text)), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def xml_problem(text) -> str | None:
    """Why ``text`` cannot be written into an XML (URDF) file, or None when it can.

    XML 1.0 holds no control characters other than tab, newline and carriage return, no lone
    surrogates and neither U+FFFE nor U+FFFF, not even escaped.
    """
    for k, ch in enumerate(str(text)):
        code = ord(ch)
        if code in (0x9, 0xA, 0xD) or 0x20 <= code <= 0xD7FF or 0xE000 <= code <= 0xFFFD or 0x10000 <= code <= 0x10FFFF:
            continue
        # (every character XML refuses is a control, a surrogate or a noncharacter: none has a Unicode name)
        return f"character {k + 1} is U+{code:04X} (a control character), which XML cannot hold"
    return None


def plain_label(text) -> str:
    """A legend or title label matplotlib draws as written (no hidden '_' labels, controls visible).

    Figures are drawn with ``text.parse_math`` off, so ``$...$`` is not mathtext; a label that
    starts with '_' would be left out of a legend, so it gets a leading space.
    """
    text = one_line(text)
    return f" {text}" if text.startswith("_") else text


def fixed(value: float, digits: int) -> str:
    """``value`` with ``digits`` decimals as people read it: a value that rounds to zero is ``0.000``, never
    ``-0.000`` (a difference of -2e-7 mm is no difference with a sign)."""
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text


#: the terminal width the summaries are laid out for (their tables fit it; prose lines are wrapped to it)
TERMINAL_WIDTH = 100


def wrapped(lines, width: int = TERMINAL_WIDTH) -> list[str]:
    """Summary ``lines`` for a terminal: a prose line longer than ``width`` is wrapped at spaces, its
    continuation indented two more columns; a table row (columns aligned by runs of spaces, or a Markdown
    ``|`` row) and a line of one long word (a path) stay as they are, so nothing is cut or re-aligned."""
    out = []
    for line in lines:
        body = line.lstrip(" ")
        if len(line) <= width or body.startswith("|") or re.search(r"\S {2,}\S", body):
            out.append(line)
            continue
        indent = line[:len(line) - len(body)]
        out += textwrap.wrap(body, width=width, initial_indent=indent, subsequent_indent=indent + "  ",
                             break_long_words=False, break_on_hyphens=False) or [line]
    return out
