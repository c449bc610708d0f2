"""A small reader for the YAML that rosbag2 writes as ``metadata.yaml`` (docs/formats.md#rosbag2-folders).

rosbag2 (yaml-cpp, and rosbags' ruamel writer) emits block mappings and sequences (sequences
indented under their key or not), plain, single- and double-quoted scalars (double-quoted ones
with escapes, possibly continued over several lines), ``~``/``null``, flow collections such as
``[]``, ``{}`` or ``[a, b]``, and literal/folded block scalars (``|``, ``>``). That subset is
what :func:`parse_yaml` reads; anchors, aliases, tags, multi-document streams and complex keys
are refused with a ``ValueError`` naming the line, so a damaged or foreign file is never
misread. No PyYAML needed.
"""
from __future__ import annotations

import re

_KEY = re.compile(r"""^(?P<key>"(?:[^"\\]|\\.)*"|'(?:[^']|'')*'|[^\s#'"\[\]{},:][^#]*?)\s*:(?:\s+|$)""")
_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9_]*)$")
_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")
_ESC = {"0": "\0", "a": "\a", "b": "\b", "t": "\t", "\t": "\t", "n": "\n", "v": "\v", "f": "\f",
        "r": "\r", "e": "\x1b", " ": " ", '"': '"', "/": "/", "\\": "\\", "N": "\x85", "_": "\xa0"}


class _Lines:
    def __init__(self, text: str):
        self.lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        self.i = 0

    def skip_blank(self):
        while self.i < len(self.lines):
            s = self.lines[self.i].strip()
            if s and not s.startswith("#") and s not in ("---", "..."):
                return
            if s == "---" and self.i > 0 and any(x.strip() and not x.strip().startswith("#")
                                                 for x in self.lines[:self.i]):
                raise ValueError(f"line {self.i + 1}: a second YAML document")
            self.i += 1

    def peek(self):
        """(indent, content without comment) of the next non-blank line, or None at the end."""
        self.skip_blank()
        if self.i >= len(self.lines):
            return None
        line = self.lines[self.i]
        if "\t" in line[:len(line) - len(line.lstrip())]:
            raise ValueError(f"line {self.i + 1}: tab in the indentation")
        return len(line) - len(line.lstrip(" ")), _strip_comment(line.strip())


def _strip_comment(s: str) -> str:
    """Drop a trailing `` # comment`` outside quotes."""
    quote = None
    for k, ch in enumerate(s):
        if quote:
            if ch == "\\" and quote == '"':
                continue
            if ch == quote:
                quote = None
        elif ch in "'\"" and (k == 0 or s[k - 1] in " :[{,-"):
            quote = ch
        elif ch == "#" and (k == 0 or s[k - 1] in " \t"):
            return s[:k].rstrip()
    return s


def parse_yaml(text: str):
    """The value of a YAML document in rosbag2's subset (dicts, lists, str, int, float, bool,
    None). ``ValueError("line N: ...")`` for anything outside that subset or malformed."""
    r = _Lines(text)
    head = r.peek()
    if head is None:
        return None
    value = _block(r, head[0])
    if r.peek() is not None:
        raise ValueError(f"line {r.i + 1}: unexpected text after the document "
                         "(indentation does not match)")
    return value


def _block(r: _Lines, indent: int):
    ind, s = r.peek()
    if s.startswith("- ") or s == "-":
        return _sequence(r, ind)
    if _KEY.match(s):
        return _mapping(r, ind)
    r.i += 1
    return _scalar(s, r, ind)


def _mapping(r: _Lines, indent: int) -> dict:
    out = {}
    while (nxt := r.peek()) is not None:
        ind, s = nxt
        if ind < indent:
            break
        if ind > indent:
            raise ValueError(f"line {r.i + 1}: unexpected indentation")
        m = _KEY.match(s)
        if not m:
            if s.startswith("- "):
                break  # a sequence at the parent key's indentation ends this mapping
            raise ValueError(f"line {r.i + 1}: expected 'key: value'")
        key = _unquote(m.group("key").strip(), r.i + 1)
        if key in out:
            raise ValueError(f"line {r.i + 1}: duplicate key {key!r}")
        rest = s[m.end():].strip()
        r.i += 1
        out[key] = _value_after_key(r, rest, indent)
    return out


def _value_after_key(r: _Lines, rest: str, indent: int):
    if rest and rest[0] in "&*!":
        raise ValueError(f"line {r.i}: anchors, aliases and tags are not supported")
    if rest and rest[0] in "|>":
        return _block_scalar(r, rest, indent)
    if rest:
        return _scalar(rest, r, indent)
    nxt = r.peek()
    if nxt is None:
        return None
    ind, s = nxt
    if ind > indent and not (s.startswith("- ") or s == "-" or _KEY.match(s)):
        r.i += 1
        return _scalar(s, r, indent)  # a scalar on the lines after its key
    if ind > indent or (ind == indent and (s.startswith("- ") or s == "-")):
        return _block(r, ind)
    return None


def _sequence(r: _Lines, indent: int) -> list:
    out = []
    while (nxt := r.peek()) is not None:
        ind, s = nxt
        if ind != indent or not (s.startswith("- ") or s == "-"):
            if ind > indent:
                raise ValueError(f"line {r.i + 1}: unexpected indentation")
            break
        rest = s[1:].strip()
        if not rest:
            r.i += 1
            nxt = r.peek()
            out.append(_block(r, nxt[0]) if nxt is not None and nxt[0] > indent else None)
            continue
        item_indent = indent + (len(s) - len(rest))
        if rest.startswith("- ") or rest == "-" or (_KEY.match(rest) and rest[0] not in "[{"):
            # "- key: value" / "- - x" start a block whose lines sit at the item's indentation
            r.lines[r.i] = " " * item_indent + rest
            out.append(_block(r, item_indent))
        else:
            r.i += 1
            out.append(_block_scalar(r, rest, indent) if rest[0] in "|>" else _scalar(rest, r, indent))
    return out


def _block_scalar(r: _Lines, head: str, indent: int) -> str:
    style, chomp = head[0], head[1:].strip()
    if chomp not in ("", "-", "+"):
        raise ValueError(f"line {r.i}: block scalar indicator {head!r} not supported")
    body = []
    while r.i < len(r.lines):
        line = r.lines[r.i]
        if line.strip() and len(line) - len(line.lstrip(" ")) <= indent:
            break
        body.append(line)
        r.i += 1
    while body and not body[-1].strip():
        body.pop()
    if not body:
        return ""
    cut = min(len(x) - len(x.lstrip(" ")) for x in body if x.strip())
    body = [x[cut:] for x in body]
    text = "\n".join(body) if style == "|" else _fold(body)
    return text if chomp == "-" else text + "\n"


def _fold(lines):
    out, prev_blank = "", True
    for x in lines:
        if not x.strip():
            out += "\n"
            prev_blank = True
        else:
            out += ("" if prev_blank else " ") + x
            prev_blank = False
    return out


def _scalar(s: str, r: _Lines, indent: int):
    if s[0] in "'\"":
        return _quoted(s, r)
    if s[0] in "[{":
        start = r.i
        while not _balanced(s):  # a flow collection continued on the next lines
            if r.i >= len(r.lines):
                raise ValueError(f"line {start}: unterminated flow collection")
            s += "\n" + _strip_comment(r.lines[r.i].strip())
            r.i += 1
        return _flow_all(s, start)
    if s[0] in "&*!%@`":
        raise ValueError(f"line {r.i}: {s[0]!r} (anchors, aliases, tags) not supported")
    if ": " in s or s.endswith(":"):
        raise ValueError(f"line {r.i}: a mapping cannot start on the line of its key")
    # plain scalars may continue on more-indented lines (folded with spaces)
    while (nxt := r.peek()) is not None and nxt[0] > indent and not _KEY.match(nxt[1]):
        s += " " + nxt[1]
        r.i += 1
    return _plain(s)


def _plain(s: str):
    low = s.lower()
    if low in ("~", "null", ""):
        return None
    if low in ("true", "false"):
        return low == "true"
    if _INT.match(s):
        return int(s.replace("_", ""))
    if _FLOAT.match(s):
        return float(s.replace("_", ""))
    if low in (".inf", "+.inf", "-.inf", ".nan"):
        return float(low.replace(".", ""))
    return s


def _quoted(s: str, r: _Lines) -> str:
    """A quoted scalar starting at ``s`` (r.i is the line after it), maybe over several lines."""
    q, start = s[0], r.i
    text = s
    while _closing(text, q) is None:
        if r.i >= len(r.lines):
            raise ValueError(f"line {start}: unterminated {q}-quoted string")
        text += "\n" + r.lines[r.i].strip()
        r.i += 1
    end = _closing(text, q)
    if text[end + 1:].strip():
        raise ValueError(f"line {r.i}: text after a quoted string")
    return _unquote(text[:end + 1], start)


def _closing(text: str, q: str):
    k = 1
    while k < len(text):
        if q == '"' and text[k] == "\\":
            k += 2
            continue
        if text[k] == q:
            if q == "'" and text[k + 1:k + 2] == "'":
                k += 2
                continue
            return k
        k += 1
    return None


def _unquote(s: str, line: int) -> str:
    if not s or s[0] not in "'\"":
        return s
    body = s[1:-1]
    # line folding of multi-line quoted scalars: a break becomes a space, an empty line a \n
    parts = body.split("\n")
    if len(parts) > 1:
        out = parts[0].rstrip(" ")
        for p in parts[1:]:
            if s[0] == '"' and (len(out) - len(out.rstrip("\\"))) % 2 == 1:
                out = out[:-1] + p  # an escaped line break joins the lines
            elif not p:
                out += "\n"
            else:
                out += ("" if not out or out.endswith("\n") else " ") + p
        body = out
    if s[0] == "'":
        return body.replace("''", "'")
    out, k = [], 0
    while k < len(body):
        ch = body[k]
        if ch != "\\":
            out.append(ch)
            k += 1
            continue
        e = body[k + 1:k + 2]
        if e in _ESC:
            out.append(_ESC[e])
            k += 2
        elif e in ("x", "u", "U"):
            n = {"x": 2, "u": 4, "U": 8}[e]
            try:
                out.append(chr(int(body[k + 2:k + 2 + n], 16)))
            except ValueError:
                raise ValueError(f"line {line}: bad escape \\{e}{body[k + 2:k + 2 + n]}") from None
            k += 2 + n
        else:
            raise ValueError(f"line {line}: unknown escape \\{e}")
    return "".join(out)


def _balanced(s: str) -> bool:
    """Whether the brackets of a flow collection close (quotes respected)."""
    depth, quote, k = 0, None, 0
    while k < len(s):
        ch = s[k]
        if quote:
            if ch == "\\" and quote == '"':
                k += 1
            elif ch == quote:
                quote = None
        elif ch in "'\"" and (k == 0 or s[k - 1] in " :[{,"):
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        k += 1
    return depth <= 0 and quote is None


def _flow_all(s: str, line: int):
    value, k = _flow(s, 0, line)
    if s[k:].strip():
        raise ValueError(f"line {line}: text after a flow collection")
    return value


def _flow(s: str, k: int, line: int):
    """Parse a flow value at s[k]; returns (value, index after it)."""
    while k < len(s) and s[k] in " \n":
        k += 1
    if k >= len(s):
        raise ValueError(f"line {line}: unterminated flow collection (one line only)")
    if s[k] in "[{":
        close = "]" if s[k] == "[" else "}"
        items, k = ([] if close == "]" else {}), k + 1
        while True:
            while k < len(s) and s[k] in " \n":
                k += 1
            if k < len(s) and s[k] == close:
                return items, k + 1
            if close == "]":
                v, k = _flow(s, k, line)
                items.append(v)
            else:
                key, k = _flow(s, k, line)
                while k < len(s) and s[k] in " \n":
                    k += 1
                if k >= len(s) or s[k] != ":":
                    raise ValueError(f"line {line}: expected ':' in a flow mapping")
                v, k = _flow(s, k + 1, line)
                items[key] = v
            while k < len(s) and s[k] in " \n":
                k += 1
            if k < len(s) and s[k] == ",":
                k += 1
            elif k >= len(s) or s[k] != close:
                raise ValueError(f"line {line}: expected ',' or {close!r} in a flow collection")
    if s[k] in "'\"":
        end = _closing(s[k:], s[k])
        if end is None:
            raise ValueError(f"line {line}: unterminated quoted string")
        return _unquote(s[k:k + end + 1], line), k + end + 1
    m = re.compile(r"[^,\]}:]*(?::(?![ \n])[^,\]}:]*)*").match(s, k)
    return _plain(re.sub(r"\s*\n\s*", " ", m.group(0).strip())), m.end()
