"""Hypothesis strategies that mutate parsed documents (dicts/lists) and raw bytes.

Used by the scenario-TOML and gain-set-JSON fuzzers: values, types, deleted/inserted keys, huge
numbers, NaN/inf, nested junk, and byte-level edits of the serialised text.
"""
from __future__ import annotations

import copy
from typing import Any

from hypothesis import strategies as st

#: strings that mean something somewhere in a scenario or gain set, or are hostile
NASTY_STRINGS = [
    "", " ", "J", "Fv", "Fc", "Fs", "vs", "delta", "r", "n1", "k", "comp_scale", "alpha", "pi",
    "S1", "S3", "S5", "S6", "S7", "place", "acker", "lqr", "coulomb", "stribeck-exp", "asymmetric",
    "rotating-arm-4.1", "rotating-arm-6.1", "furuta", "two-contact-stage", "workbench.gainset",
    "-J*r**2", "1/0", "0/0", "sqrt(-1)", "log(0)", "9**9**9", "((9**64)**64)**64", "1e999", "-1e999",
    "nan", "inf", "__import__('os').system('true')", "J.__class__", "lambda: 0", "a\nb", "\x00",
    "é", "\u202e", "x" * 600, "(" * 60 + "1" + ")" * 60, "2025-01-01T00:00:00+00:00",
    # rich markup, emoji codes, look-alike Unicode (NFKC folds these onto ASCII names)
    "[/bold]", "[/]", "[bold]x[/bold]", "[red]", "[link=file:///etc/passwd]x[/link]", ":smile:",
    "\U0001d40ad", "\uff2a", "\uff53\uff51\uff52\uff54(J)", "J\u0301", "\u2212J", "K\u200bd",
]
KEYS = st.one_of(st.sampled_from(["name", "structure", "plant", "library", "params", "design", "gains",
                                  "initial", "x0", "xhat0", "t_end", "compensation", "law", "method",
                                  "poles", "Q", "R", "output", "N", "L", "k", "K", "Ky", "scale", "A", "B",
                                  "C", "E", "friction", "positive", "negative", "states", "outputs",
                                  "format", "format_version", "n", "m", "p", "lambda", "certificate",
                                  "J", "Fs", "Fc", "a\nb", "", "__class__"]),
                 st.text(max_size=12))
HUGE = [10 ** 400, -(10 ** 400), 2 ** 63, -(2 ** 63) - 1, 1e308, -1e308, 5e-324, 0, -0.0, 1, -1,
        float("nan"), float("inf"), float("-inf")]
ATOMS = st.one_of(
    st.none(), st.booleans(), st.integers(-(2 ** 70), 2 ** 70), st.sampled_from(HUGE),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20), st.sampled_from(NASTY_STRINGS))
JUNK = st.recursive(ATOMS, lambda c: st.lists(c, max_size=4) | st.dictionaries(KEYS, c, max_size=4),
                    max_leaves=10)
#: TOML has no null; the TOML fuzzers use these instead
TOML_ATOMS = st.one_of(st.booleans(), st.integers(-(2 ** 63), 2 ** 63 - 1),
                       st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(NASTY_STRINGS))

ACTIONS = ("replace", "delete", "insert", "wrap", "stringify", "scale", "negate", "deep")


def _containers(doc: Any, path=()) -> list[tuple]:
    """Every (path, container) in the document, the root included."""
    out = [(path, doc)]
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        if isinstance(v, (dict, list)):
            out += _containers(v, path + (k,))
    return out


def mutate(data: st.DataObject, doc: Any, n_max: int = 4, junk=JUNK) -> tuple[Any, list[str]]:
    """A deep copy of ``doc`` with 1 … n_max random edits; returns (new doc, descriptions)."""
    doc = copy.deepcopy(doc)
    log = []
    for _ in range(data.draw(st.integers(1, n_max), label="n_edits")):
        places = _containers(doc)
        path, box = data.draw(st.sampled_from(places), label="where")
        keys = list(box.keys()) if isinstance(box, dict) else list(range(len(box)))
        action = data.draw(st.sampled_from(ACTIONS), label="action")
        if action == "insert" or not keys:
            value = data.draw(junk, label="value")
            if isinstance(box, dict):
                key = data.draw(KEYS, label="key")
                box[key] = value
                log.append(f"insert {path + (key,)} = {value!r:.60}")
            else:
                box.append(value)
                log.append(f"append {path} {value!r:.60}")
            continue
        key = data.draw(st.sampled_from(keys), label="key")
        old = box[key]
        if action == "delete":
            del box[key]
        elif action == "replace":
            box[key] = data.draw(junk, label="value")
        elif action == "wrap":
            box[key] = [old]
        elif action == "stringify":
            box[key] = str(old)
        elif action == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            box[key] = old * data.draw(st.sampled_from([0, -1, 1e-300, 1e-12, 1e6, 1e300, 10 ** 30]), label="factor")
        elif action == "negate" and isinstance(old, (int, float)) and not isinstance(old, bool):
            box[key] = -old
        elif action == "deep":
            v = old
            for _ in range(data.draw(st.integers(2, 60), label="depth")):
                v = [v]
            box[key] = v
        else:
            box[key] = data.draw(junk, label="value")
        log.append(f"{action} {path + (key,)}")
    return doc, log


def mutate_bytes(data: st.DataObject, raw: bytes, n_max: int = 6) -> bytes:
    """Byte-level edits: insert/replace/delete runs, duplicate or drop lines, truncate."""
    b = bytearray(raw)
    junk_bytes = st.one_of(st.binary(min_size=1, max_size=8),
                           st.sampled_from([b"[", b"]", b"{", b"}", b"=", b'"', b"'", b"\n", b"#", b".",
                                            b"\xff", b"\xc3", b"\x00", b"[[", b"]]", b"nan", b"inf",
                                            b"1e999", b"9" * 40, b"\r\n", b"\\u0000", b"\\"]))
    for _ in range(data.draw(st.integers(1, n_max), label="n_byte_edits")):
        op = data.draw(st.sampled_from(["insert", "replace", "delete", "dup_line", "drop_line", "truncate"]),
                       label="op")
        pos = data.draw(st.integers(0, max(len(b) - 1, 0)), label="pos")
        if op == "insert":
            b[pos:pos] = data.draw(junk_bytes, label="bytes")
        elif op == "replace":
            chunk = data.draw(junk_bytes, label="bytes")
            b[pos:pos + len(chunk)] = chunk
        elif op == "delete":
            del b[pos:pos + data.draw(st.integers(1, 16), label="len")]
        elif op in ("dup_line", "drop_line"):
            lines = bytes(b).split(b"\n")
            i = data.draw(st.integers(0, len(lines) - 1), label="line")
            if op == "dup_line":
                lines.insert(i, lines[i])
            else:
                del lines[i]
            b = bytearray(b"\n".join(lines))
        else:
            del b[pos:]
    return bytes(b)
