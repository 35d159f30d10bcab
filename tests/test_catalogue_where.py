"""``bench runs --where`` and ``--sort``: the grammar round trips, its logic is SQL's, and no text breaks it.

The filter is evaluated in Python and never reaches SQL; SQLite serves here only as the oracle of
three-valued logic (a comparison with an unknown value is unknown, and so is its negation).
"""

from __future__ import annotations

import math
import sqlite3

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.catalogue.where import (
    EQUAL_RTOL,
    All,
    Any_,
    Compare,
    Not,
    WhereError,
    matches,
    parse,
    sort_keys,
    sorted_rows,
    truth,
)

FIELDS = {"pressure_bar": "number", "frequency_hz": "number", "oscillation": "text", "file": "text"}
NUMBERS = st.sampled_from([-1.5, 0.0, 1.4, 1.8, 1.8 * (1 + 1e-12), 40.386, 1e6])
TEXTS = st.sampled_from(["", "sustained", "none", "Sus", "run-1.h5", "a b"])


def _compare() -> st.SearchStrategy[Compare]:
    number = st.builds(Compare, st.sampled_from(["pressure_bar", "frequency_hz"]),
                       st.sampled_from(["<", "<=", ">", ">=", "=", "!="]), NUMBERS)
    text = st.builds(Compare, st.sampled_from(["oscillation", "file"]), st.sampled_from(["=", "!=", "~"]), TEXTS)
    return number | text


NODES = st.recursive(_compare(), lambda inner: st.one_of(
    st.builds(Not, inner),
    st.builds(All, st.lists(inner, min_size=2, max_size=3).map(tuple)),
    st.builds(Any_, st.lists(inner, min_size=2, max_size=3).map(tuple)),
), max_leaves=8)
ROWS = st.fixed_dictionaries({"pressure_bar": st.none() | NUMBERS, "frequency_hz": st.none() | NUMBERS,
                              "oscillation": st.none() | TEXTS, "file": st.none() | TEXTS})


def render(node) -> str:
    """The filter's text, every sub-term in parentheses (so the tree comes back as it went)."""
    if isinstance(node, Not):
        return f"not ({render(node.term)})"
    if isinstance(node, All | Any_):
        word = " and " if isinstance(node, All) else " OR "  # keywords in any case
        return word.join(f"({render(t)})" for t in node.terms)
    value = repr(node.value) if isinstance(node.value, float) else f"'{node.value}'"
    return f"{node.field} {node.op} {value}"


def to_sql(node) -> str:
    """The same filter in SQL, for the oracle (numbers equal to EQUAL_RTOL, ``~`` as instr)."""
    if isinstance(node, Not):
        return f"(NOT {to_sql(node.term)})"
    if isinstance(node, All | Any_):
        return "(" + (" AND " if isinstance(node, All) else " OR ").join(to_sql(t) for t in node.terms) + ")"
    f, v = node.field, node.value
    if isinstance(v, str):
        literal = "'" + v.replace("'", "''") + "'"
        return {"~": f"(instr(lower({f}), lower({literal})) > 0)", "=": f"({f} = {literal})",
                "!=": f"({f} != {literal})"}[node.op]
    close = f"(abs({f} - {v!r}) <= {EQUAL_RTOL!r} * max(abs({f}), abs({v!r})))"
    return {"=": close, "!=": f"(NOT {close})"}.get(node.op, f"({f} {node.op} {v!r})")


@given(NODES)
@settings(derandomize=True, max_examples=300, deadline=None)
def test_a_rendered_filter_parses_back_to_its_tree(node):
    assert parse(render(node), FIELDS) == node


@given(NODES, ROWS)
@settings(derandomize=True, max_examples=400, deadline=None)
def test_the_filter_logic_is_sqls_three_valued_logic(node, row):
    with sqlite3.connect(":memory:") as db:
        db.execute("CREATE TABLE t (pressure_bar REAL, frequency_hz REAL, oscillation TEXT, file TEXT)")
        db.execute("INSERT INTO t VALUES (:pressure_bar, :frequency_hz, :oscillation, :file)", row)
        (value,) = db.execute(f"SELECT {to_sql(node)} FROM t").fetchone()
    expected = None if value is None else bool(value)
    assert truth(node, row) is expected
    assert matches(node, row) is (expected is True)


@given(st.text(max_size=40))
@settings(derandomize=True, max_examples=500, deadline=None)
def test_any_text_parses_or_is_a_where_error(text):
    try:
        node = parse(text, FIELDS)
    except WhereError as exc:
        assert str(exc) and "\n" not in str(exc).replace(text, "")
    else:
        assert isinstance(node, Compare | Not | All | Any_)


@pytest.mark.parametrize(("text", "row", "selected"), [
    ("pressure_bar>1.5", {"pressure_bar": 1.8}, True),
    ("pressure_bar=1.8", {"pressure_bar": 1.8000000000000003}, True),  # 9 significant digits
    ("pressure_bar=1.8", {"pressure_bar": 1.8001}, False),
    ("pressure_bar>=-1e3", {"pressure_bar": -5.0}, True),
    ("oscillation~SUST", {"oscillation": "sustained"}, True),
    ("oscillation=\"none\"", {"oscillation": "none"}, True),
    ("not pressure_bar<1.6", {"pressure_bar": None}, False),  # unknown stays unknown
    ("pressure_bar<1.6 or file~.h5", {"pressure_bar": None, "file": "x.h5"}, True),
    ("(pressure_bar<1 or pressure_bar>2) and not oscillation=none", {"pressure_bar": 2.5, "oscillation": "x"}, True),
])
def test_known_answers(text, row, selected):
    assert matches(parse(text, FIELDS), row) is selected


@pytest.mark.parametrize(("text", "says"), [
    ("", "empty filter"),
    ("   ", "empty filter"),
    ("pressure_bar", "filter ends where an operator after pressure_bar was expected"),
    ("pressure_bar ~ 1", "pressure_bar is a number: after it one of"),
    ("pressure_bar > nan", "is not a finite number"),
    ("pressure_bar > 1 pressure_bar < 2", "unexpected 'pressure_bar' at character 18 (join conditions with and/or)"),
    ("(pressure_bar > 1", "filter ends where ')' was expected"),
    ("pressure_bar > 1)", "unexpected ')'"),
    ("and > 1", "expected a field name at character 1"),
    ("pressure_bar > 1; DROP TABLE runs", "'1;' is not a finite number"),
    ("file = 'x'; DROP TABLE runs", "unexpected ';' at character 11"),
    ("mass > 1", "unknown field 'mass'; the fields are: pressure_bar, frequency_hz, oscillation, file"),
])
def test_bad_filters_say_what_and_where(text, says):
    with pytest.raises(WhereError) as info:
        parse(text, FIELDS)
    assert says in str(info.value)


def test_sort_keys_and_rows():
    assert sort_keys("pressure_bar, -frequency_hz", FIELDS) == (("pressure_bar", False), ("frequency_hz", True))
    rows = [{"p": 2.0, "f": 1.0}, {"p": None, "f": 3.0}, {"p": 1.0, "f": 2.0}, {"p": 2.0, "f": 5.0},
            {"p": math.nan, "f": 0.0}]
    by = sorted_rows(rows, (("p", True), ("f", False)))
    assert [(r["p"], r["f"]) for r in by][:3] == [(2.0, 1.0), (2.0, 5.0), (1.0, 2.0)]
    assert [r["f"] for r in by][3:] == [0.0, 3.0]  # unknown last, by the next key
    with pytest.raises(WhereError, match="an empty key"):
        sort_keys("pressure_bar,", FIELDS)


@given(st.lists(st.none() | st.floats(allow_nan=False, allow_infinity=False), max_size=12), st.booleans())
@settings(derandomize=True, max_examples=200, deadline=None)
def test_sorting_is_a_permutation_known_values_ordered_unknown_last(values, descending):
    rows = [{"x": v, "i": i} for i, v in enumerate(values)]
    out = sorted_rows(rows, (("x", descending),))
    assert sorted(r["i"] for r in out) == list(range(len(values)))
    known = [r["x"] for r in out if r["x"] is not None]
    assert known == sorted(known, reverse=descending)
    assert all(r["x"] is None for r in out[len(known):])
