"""Writing TOML: the small subset qm's tools write (launch files, config overlays, disturbance
lists): tables of booleans, integers, floats, strings and (nested) arrays of those.

    dumps({"admittance": {"mu": 0.3}})      -> '[admittance]\\nmu = 0.3\\n'
    value("a \\"b\\"")                        -> '"a \\\\"b\\\\""'

Every output is checked by parsing it back with tomllib (so a writer bug cannot go unnoticed).
"""

import json
import math
import tomllib
from pathlib import Path

__all__ = ["value", "dumps", "write"]


def value(v):
    """v as a TOML value (bool, int, float, str, or a list of those)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return repr(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        # A JSON string (ASCII, control characters and non-ASCII as \uXXXX) is a TOML basic
        # string, but for DEL, which JSON leaves as is and TOML wants escaped.
        return json.dumps(v).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError("cannot write %r as TOML" % (v,))


def _is_table(v):
    return isinstance(v, dict)


def _is_table_array(v):
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _key(k):
    k = str(k)
    if k and all(c.isalnum() or c in "-_" for c in k) and k.isascii():
        return k
    return json.dumps(k)


def _emit(table, prefix, lines):
    plain = [(k, v) for k, v in table.items() if not _is_table(v) and not _is_table_array(v)]
    for k, v in plain:
        lines.append("%s = %s" % (_key(k), value(v)))
    for k, v in table.items():
        name = prefix + [_key(k)]
        if _is_table(v):
            if lines:
                lines.append("")
            lines.append("[%s]" % ".".join(name))
            _emit(v, name, lines)
        elif _is_table_array(v):
            for item in v:
                if lines:
                    lines.append("")
                lines.append("[[%s]]" % ".".join(name))
                _emit(item, name, lines)


def dumps(doc):
    """A TOML document for a dict of tables / arrays of tables / values; parsed back and compared
    before it is returned."""
    lines = []
    _emit(doc, [], lines)
    text = "\n".join(lines) + "\n"
    back = tomllib.loads(text)
    if not _same(back, doc):
        raise ValueError("toml_write: %r does not read back as written:\n%s" % (doc, text))
    return text


def _same(a, b):
    if isinstance(b, dict):
        return isinstance(a, dict) and a.keys() == {str(k) for k in b} and all(_same(a[str(k)], v) for k, v in b.items())
    if isinstance(b, (list, tuple)):
        return isinstance(a, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(b, float) and math.isnan(b):
        return isinstance(a, float) and math.isnan(a)
    return a == b and type(a) is type(b)


def write(doc, path):
    """Writes dumps(doc) to path; returns the Path."""
    p = Path(path)
    p.write_text(dumps(doc))
    return p
