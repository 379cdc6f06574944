"""The voice-command parser: what a speech recogniser hands over -> a cell id, or a 422 saying why."""

import pytest

from domain.command import CommandError, parse_command
from services.common.http import status_of


@pytest.mark.parametrize(
    ("text", "cell"),
    [
        ("open 13", 13),
        ("Open 13", 13),
        ("Open thirteen", 13),
        ("OPEN 7.", 7),
        ("open 0", 0),
        ("Open zero", 0),
        ("  open   19!  ", 19),
        ("open nineteen?", 19),
        ("please open cell 4", 4),
        ("Open number 12,", 12),
        ('"open ten"', 10),
    ],
)
def test_accepts_what_a_recogniser_hands_over(text, cell):
    assert parse_command(text, 20) == cell


def test_number_words_reach_the_grid_size():
    assert parse_command("open twenty-one", 36) == 21
    assert parse_command("Open thirty five", 36) == 35
    assert parse_command("open twenty", 36) == 20


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("", "empty command"),
        ("   ", "empty command"),
        ("close 13", "not an open command"),
        ("13", "not an open command"),
        ("open", "names no cell"),
        ("open please", "names no cell"),
        ("open twenty", "there is no cell 20; the grid has cells 0 to 19"),
        ("open 25", "there is no cell 25"),
        ("open 13 14", "does not name one cell number"),
        ("open thirteen fourteen", "does not name one cell number"),
        ("open -3", "does not name one cell number"),
        ("open 1.5", "does not name one cell number"),
        ("open twenty zero", "does not name one cell number"),
        ("open banana", "'banana' is not a number"),
        ("open \u0661\u0663", "does not name one cell number"),  # Arabic-Indic digits
    ],
)
def test_refuses_anything_naming_no_valid_cell(text, says):
    with pytest.raises(CommandError) as info:
        parse_command(text, 20)
    assert status_of(info.value) == 422
    assert says in info.value.message
