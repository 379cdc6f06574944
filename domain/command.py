"""The robot's voice command, as a speech recogniser hands it over: "Open 13" -> cell 13.

Accepted: the word ``open`` followed by one cell number, in digits ("open 13") or in
English words up to ninety-nine ("Open thirteen", "open twenty-one"), in any case, with
trailing punctuation ("OPEN 7.") and the filler words a recogniser may keep ("open cell
13", "please open number 4"). Everything else, and any number outside the grid, is a
:class:`CommandError` (422) whose message says what was wrong.
"""

from __future__ import annotations

import re

from domain.errors import Invalid

_ONES = {
    "zero": 0, "one": 1, "two": 2, "three": 3, "four": 4,
    "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9,
}
_TEENS = {
    "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13, "fourteen": 14,
    "fifteen": 15, "sixteen": 16, "seventeen": 17, "eighteen": 18, "nineteen": 19,
}
_TENS = {
    "twenty": 20, "thirty": 30, "forty": 40, "fifty": 50,
    "sixty": 60, "seventy": 70, "eighty": 80, "ninety": 90,
}
_FILLERS = frozenset({"please", "cell", "number", "the"})
_VERB = "open"
_EDGE_PUNCTUATION = ".,!?;:\"'()"
_WORD_HYPHEN = re.compile(r"(?<=[a-z])-(?=[a-z])")


class CommandError(Invalid):
    """A command that names no valid cell."""


def parse_command(text: str, n_cells: int) -> int:
    """The cell id that ``text`` asks to open, for a grid of ``n_cells`` cells (ids 0..n-1)."""
    shown = text.strip()
    if not shown:
        raise CommandError("empty command; say e.g. 'Open 13'")
    lowered = _WORD_HYPHEN.sub(" ", shown.lower())
    words = [w.strip(_EDGE_PUNCTUATION) for w in lowered.split()]
    words = [w for w in words if w and w not in _FILLERS]
    if not words or words[0] != _VERB:
        raise CommandError(f"{shown!r} is not an open command; say e.g. 'Open 13'")
    rest = words[1:]
    if not rest:
        raise CommandError(f"{shown!r} names no cell; say e.g. 'Open 13'")
    cell = _number(rest)
    if cell is None:
        raise CommandError(
            f"{shown!r} does not name one cell number: {' '.join(rest)!r} is not a number "
            "in digits or in words (zero to ninety-nine)"
        )
    if cell >= n_cells:
        raise CommandError(f"{shown!r}: there is no cell {cell}; the grid has cells 0 to {n_cells - 1}")
    return cell


def _number(words: list[str]) -> int | None:
    """A non-negative integer from one digits token or an English number below 100."""
    if len(words) == 1:
        word = words[0]
        if word.isascii() and word.isdigit():
            return int(word)
        for table in (_ONES, _TEENS, _TENS):
            if word in table:
                return table[word]
        return None
    if len(words) == 2 and words[0] in _TENS and words[1] in _ONES and words[1] != "zero":
        return _TENS[words[0]] + _ONES[words[1]]
    return None
