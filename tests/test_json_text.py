"""The documents' JSON text: the same value as the json module's, indented by structure."""

from __future__ import annotations

import json
import math

from hypothesis import given
from hypothesis import strategies as st

from gpsg_viz.json_text import Lines, dumps

scalars = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text()
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=30,
)


@given(values)
def test_the_text_parses_to_the_value(value):
    assert json.loads(dumps(value)) == value


def test_objects_are_indented_and_a_list_of_records_is_one_record_per_line():
    document = {
        "windows_s": [[17.0, 47.0], [27.0, 57.0]],
        "vector": [1.0, 0.0, 0.0],
        "outages": [{"start_s": 17.0, "at": {"10s": 1.5}}, {"start_s": 27.0, "at": {}}],
        "nested": [{"deeper": [{"x": 1}]}],
        "empty": [],
    }
    assert dumps(document).splitlines() == [
        "{",
        '  "windows_s": [',
        "    [17.0, 47.0],",
        "    [27.0, 57.0]",
        "  ],",
        '  "vector": [1.0, 0.0, 0.0],',
        '  "outages": [',
        '    {"start_s": 17.0, "at": {"10s": 1.5}},',
        '    {"start_s": 27.0, "at": {}}',
        "  ],",
        '  "nested": [',
        "    {",
        '      "deeper": [',
        '        {"x": 1}',
        "      ]",
        "    }",
        "  ],",
        '  "empty": []',
        "}",
    ]


def test_names_and_numbers_are_written_as_the_json_module_writes_them():
    value = {3: math.nan, None: math.inf, False: -0.0, 2.5: 1e-05}
    assert dumps(value) == json.dumps(value, indent=2)  # no list: the same text


def test_a_default_turns_what_json_cannot_write():
    class Version:
        def __str__(self) -> str:
            return "1.2"

    assert json.loads(dumps({"v": Version()}, default=str)) == {"v": "1.2"}


def test_lines_written_already_are_laid_out_as_their_records():
    records = [{"start_s": 17.0, "at": {"10s": 1.5}}, {"start_s": 27.0, "at": {}}]
    lines = Lines([json.dumps(r, separators=(", ", ": ")) for r in records])
    nested = {"sweep": {"methods": {"vd9": {"outages": records, "empty": []}}}}
    written = {"sweep": {"methods": {"vd9": {"outages": lines, "empty": Lines([])}}}}
    assert dumps(written) == dumps(nested)
