"""Markdown building blocks of the verification report: the section
titles, wrapped paragraphs, tables, numbers and shortened expressions.
"""

import re
import textwrap

__all__ = [
    "SECTION_TITLES",
    "LINE_WIDTH",
    "SHOWN_EXPRESSION_CHARACTERS",
    "blocks",
    "number",
    "paragraph",
    "shortened",
    "table",
    "yes_no",
]

SECTION_TITLES = (
    "## 1. Symbolic derivation of g(x~; s)",
    "## 2. Lipschitz constants (Lemmas 2, 3, 4)",
    "## 3. Prediction error (Lemma 1) and the feasibility bound on xi",
    "## 4. Stability",
)

# Prose paragraphs are wrapped at this many characters.
LINE_WIDTH = 88

# How much of a long expression the report shows.
SHOWN_EXPRESSION_CHARACTERS = 120

# A word that Markdown would read as a list, quote, heading or rule marker
# at the start of a line: it is kept on the line of the word before it.
_LINE_START_HAZARD = re.compile(r"^([-+*_=]+|>.*|#+|\d+[.)])$")


def paragraph(text: str) -> str:
    """``text`` wrapped at :data:`LINE_WIDTH`, no line opening with a marker."""
    words = []
    for word in text.split():
        if words and _LINE_START_HAZARD.match(word):
            words[-1] += "\0" + word
        else:
            words.append(word)
    lines = textwrap.wrap(
        " ".join(words), LINE_WIDTH, break_long_words=False, break_on_hyphens=False
    )
    return "\n".join(line.replace("\0", " ") for line in lines)


def table(headers, rows) -> str:
    """A Markdown table of ``rows`` under ``headers``."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def number(x, digits=4) -> str:
    """``x`` to ``digits`` significant digits."""
    return f"{x:.{digits}g}"


def yes_no(flag: bool, yes: str = "yes", no: str = "NO") -> str:
    """``yes`` if ``flag``, else ``no``."""
    return yes if flag else no


def blocks(*blocks: str) -> str:
    """The blocks as paragraphs (separated by a blank line)."""
    return "\n\n".join(blocks)


def shortened(expression: str) -> str:
    """``expression`` cut at a space within
    :data:`SHOWN_EXPRESSION_CHARACTERS`, with " ..." when cut."""
    if len(expression) <= SHOWN_EXPRESSION_CHARACTERS:
        return expression
    return expression[:SHOWN_EXPRESSION_CHARACTERS].rsplit(" ", 1)[0] + " ..."
