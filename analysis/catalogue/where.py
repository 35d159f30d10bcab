"""The small filter language of ``bench runs --where`` and its sort keys, parsed and evaluated in Python.

A filter is never turned into SQL: it is parsed here into a tree of frozen dataclasses and
evaluated on each listing row (a ``dict`` of field name to number, text or None). The grammar::

    expr       := conjunct ("or" conjunct)*
    conjunct   := negation ("and" negation)*
    negation   := "not" negation | "(" expr ")" | comparison
    comparison := FIELD OP VALUE
    OP         := "<" | "<=" | ">" | ">=" | "=" | "==" | "!=" | "~"
    VALUE      := a number, a 'quoted' or "quoted" text, or a bare word

``and``, ``or`` and ``not`` are keywords in any case. A field is one of the listing's
(:data:`analysis.catalogue.entries.FIELDS`), of kind number or text: a number field compares with
a number (``=`` and ``!=`` to 9 significant digits, so ``pressure_bar=1.8`` matches a setting
stored as 1.8e5 Pa), a text field with a text by ``=``, ``!=`` (exact) or ``~`` (contains,
ignoring case). A field the row does not know (None: not analysed, not set, not a run file)
makes its comparison unknown, as SQL's NULL does (:func:`truth`): a row is selected only where
the whole filter is true.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: Operators by kind of field.
NUMBER_OPS = ("<", "<=", ">", ">=", "=", "==", "!=")
TEXT_OPS = ("=", "==", "!=", "~")
#: Relative tolerance of ``=`` and ``!=`` on numbers [-]: 9 significant digits.
EQUAL_RTOL = 1e-9

_TOKEN = re.compile(r"""
    \s*(?:
      (?P<lpar>\() | (?P<rpar>\)) |
      (?P<op><=|>=|==|!=|<|>|=|~) |
      (?P<quoted>'[^']*'|"[^"]*") |
      (?P<word>[^\s()'"<>=!~]+) |
      (?P<bad>\S)
    )""", re.VERBOSE)
_KEYWORDS = ("and", "or", "not")


class WhereError(ValueError):
    """A filter or a sort key that is not of the grammar; the message says where and what is valid."""


@dataclass(frozen=True)
class Compare:
    """``field op value``: ``value`` is a float for a number field, a str for a text field."""

    field: str
    op: str
    value: float | str


@dataclass(frozen=True)
class Not:
    """The negation of ``term``."""

    term: Node


@dataclass(frozen=True)
class All:
    """Every one of ``terms`` holds."""

    terms: tuple[Node, ...]


@dataclass(frozen=True)
class Any_:
    """At least one of ``terms`` holds."""

    terms: tuple[Node, ...]


Node = Compare | Not | All | Any_


@dataclass(frozen=True)
class _Token:
    kind: str  # lpar, rpar, op, quoted, word
    text: str
    at: int  # its offset in the filter [characters]


def _tokens(text: str) -> list[_Token]:
    out = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:  # only trailing blanks are left
            break
        kind = m.lastgroup
        assert kind is not None
        value = m.group(kind)
        at = m.start(kind)
        if kind == "bad":
            raise WhereError(f"unexpected {value!r} at character {at + 1}")
        out.append(_Token(kind, value, at))
        pos = m.end()
    return out


def parse(text: str, fields: Mapping[str, str]) -> Node:
    """Parse the filter ``text`` against ``fields`` (name -> ``"number"`` or ``"text"``).

    Raises
    ------
    WhereError
        ``text`` is not of the grammar, names a field not in ``fields`` (the message lists them),
        or compares a field with a value or an operator not of its kind.
    """
    tokens = _tokens(text)
    if not tokens:
        raise WhereError("empty filter (e.g. --where \"pressure_bar>1.5 and oscillation=sustained\")")
    parser = _Parser(tokens, fields, text)
    node = parser.expr()
    if parser.i < len(tokens):
        t = tokens[parser.i]
        raise WhereError(f"unexpected {t.text!r} at character {t.at + 1} (join conditions with and/or)")
    return node


class _Parser:
    def __init__(self, tokens: list[_Token], fields: Mapping[str, str], text: str) -> None:
        self.tokens, self.fields, self.text, self.i = tokens, fields, text, 0

    def peek(self) -> _Token | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def keyword(self, word: str) -> bool:
        t = self.peek()
        if t is not None and t.kind == "word" and t.text.lower() == word:
            self.i += 1
            return True
        return False

    def take(self, what: str) -> _Token:
        t = self.peek()
        if t is None:
            raise WhereError(f"filter ends where {what} was expected")
        self.i += 1
        return t

    def expr(self) -> Node:
        terms = [self.conjunct()]
        while self.keyword("or"):
            terms.append(self.conjunct())
        return terms[0] if len(terms) == 1 else Any_(tuple(terms))

    def conjunct(self) -> Node:
        terms = [self.negation()]
        while self.keyword("and"):
            terms.append(self.negation())
        return terms[0] if len(terms) == 1 else All(tuple(terms))

    def negation(self) -> Node:
        if self.keyword("not"):
            return Not(self.negation())
        t = self.peek()
        if t is not None and t.kind == "lpar":
            self.i += 1
            node = self.expr()
            close = self.take("')'")
            if close.kind != "rpar":
                raise WhereError(f"expected ')' at character {close.at + 1}, not {close.text!r}")
            return node
        return self.comparison()

    def comparison(self) -> Node:
        name = self.take("a field name")
        if name.kind != "word" or name.text.lower() in _KEYWORDS:
            raise WhereError(f"expected a field name at character {name.at + 1}, not {name.text!r}")
        kind = self.fields.get(name.text)
        if kind is None:
            raise WhereError(f"unknown field {name.text!r}; the fields are: {', '.join(self.fields)}")
        op = self.take(f"an operator after {name.text}")
        valid = NUMBER_OPS if kind == "number" else TEXT_OPS
        if op.kind != "op" or op.text not in valid:
            raise WhereError(f"{name.text} is a {kind}: after it one of {' '.join(valid)}, not {op.text!r}")
        value = self.take(f"a value after {name.text}{op.text}")
        if value.kind not in ("word", "quoted"):
            raise WhereError(f"expected a value at character {value.at + 1}, not {value.text!r}")
        raw = value.text[1:-1] if value.kind == "quoted" else value.text
        if kind == "text":
            return Compare(name.text, "=" if op.text == "==" else op.text, raw)
        try:
            number = float(raw)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            raise WhereError(f"{name.text} is a number: {raw!r} is not a finite number")
        return Compare(name.text, "=" if op.text == "==" else op.text, number)


def matches(node: Node, row: Mapping[str, Any]) -> bool:
    """Whether ``row`` satisfies the parsed filter ``node``: only a filter that is true selects a row.

    A comparison with an unknown value (None, NaN) is unknown, and so is ``not`` of it, as in SQL:
    ``not (pressure_bar < 1.6)`` selects the runs at 1.6 bar or more, not the foreign files beside them.
    """
    return truth(node, row) is True


def truth(node: Node, row: Mapping[str, Any]) -> bool | None:
    """The filter's value on ``row`` in three-valued (Kleene) logic: True, False or None (unknown)."""
    if isinstance(node, Not):
        value = truth(node.term, row)
        return None if value is None else not value
    if isinstance(node, All | Any_):
        values = [truth(t, row) for t in node.terms]
        decisive = isinstance(node, Any_)  # or: one true decides; and: one false decides
        if decisive in values:
            return decisive
        return None if None in values else not decisive
    return _compare(node, row)


def _compare(node: Compare, row: Mapping[str, Any]) -> bool | None:
    value = row.get(node.field)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(node.value, str):
        text = str(value)
        if node.op == "~":
            return node.value.lower() in text.lower()
        return (text == node.value) == (node.op == "=")
    x, v = float(value), node.value
    if node.op in ("=", "!="):
        return math.isclose(x, v, rel_tol=EQUAL_RTOL, abs_tol=0.0) == (node.op == "=")
    return {"<": x < v, "<=": x <= v, ">": x > v, ">=": x >= v}[node.op]


def sort_keys(text: str, fields: Mapping[str, str]) -> tuple[tuple[str, bool], ...]:
    """``--sort`` as (field, descending) pairs: fields separated by commas, ``-`` before one for descending.

    Raises
    ------
    WhereError
        An empty key or a field not in ``fields`` (the message lists them).
    """
    keys = []
    for part in text.split(","):
        part = part.strip()
        descending = part.startswith("-")
        name = part[1:].strip() if descending else part
        if not name:
            raise WhereError(f"--sort {text!r}: an empty key (e.g. --sort pressure_bar,-frequency_hz)")
        if name not in fields:
            raise WhereError(f"--sort: unknown field {name!r}; the fields are: {', '.join(fields)}")
        keys.append((name, descending))
    return tuple(keys)


def sorted_rows(rows: Sequence[Mapping[str, Any]], keys: Sequence[tuple[str, bool]]) -> list[Mapping[str, Any]]:
    """``rows`` sorted by ``keys`` (stable; a row without a value sorts last in either direction)."""
    out = list(rows)
    for name, descending in reversed(keys):  # stable sorts, least significant key first
        known = [r for r in out if _known(r.get(name))]
        unknown = [r for r in out if not _known(r.get(name))]
        known.sort(key=lambda r: r[name], reverse=descending)
        out = known + unknown
    return out


def _known(value: Any) -> bool:
    return value is not None and not (isinstance(value, float) and math.isnan(value))
