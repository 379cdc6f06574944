"""Plain values as JSON carries them."""

from __future__ import annotations

from typing import Any


def whole_number(value: Any) -> Any:
    # JSON Schema's integer includes 5.0: take it as 5 (strings and booleans stay refused)
    return int(value) if type(value) is float and value.is_integer() else value


#: the largest integer every JSON reader keeps exactly (JavaScript's, and schemathesis', read
#: numbers as doubles): the bound of seeds and counts, so that a value is what it says
SAFE_INT = 2**53 - 1
