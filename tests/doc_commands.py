"""The ``heli`` command lines a Markdown page shows, as argument lists the parser can be given.

A page shows commands two ways: lines in ```` ```sh ```` blocks and inline code spans.  Both may be synopses:
``[--case 1|2]`` is an optional part with alternatives, ``[BAG ...]`` a repeatable one, ``DIR`` a placeholder.
:func:`commands` finds them (with the line they are on), :func:`expand` turns one synopsis into concrete argument
lists: every optional part left out, every optional part in with each alternative of each ``a|b`` word in turn,
placeholders replaced by real values (``paths`` gives the temporary files they name).  A placeholder this module
does not know raises :class:`UnknownPlaceholder`, naming it: a new page word is a decision, not a silent pass.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Command", "commands", "expand", "UnknownPlaceholder"]

_FENCE = re.compile(r"^\s*```")
_INLINE = re.compile(r"`([^`\n]+)`")


@dataclass(frozen=True)
class Command:
    page: str
    line: int  # 1-based
    text: str  # the synopsis, as the page writes it (a comment and a shell prefix removed)
    inline: bool

    def where(self) -> str:
        return f"{self.page}:{self.line}: {self.text}"


class UnknownPlaceholder(ValueError):
    pass


def _heli_part(segment: str) -> str | None:
    """The part of a shell segment from the ``heli`` / ``scripts/heli`` word on, or None if it has none."""
    words = segment.split()
    for i, w in enumerate(words):
        if w == "heli" or w.endswith("/heli"):
            return " ".join(["heli", *words[i + 1:]])
    return None


def _strip_comment(line: str) -> str:
    """The line without a trailing ``# comment`` (a ``#`` after whitespace, outside quotes)."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def commands(path: Path) -> list[Command]:
    """Every heli command line of the page: code-block lines (a line that starts with ``[`` or ``--`` continues
    the one above) and inline spans."""
    out: list[Command] = []
    in_block = False
    last: Command | None = None
    for n, raw in enumerate(path.read_text().splitlines(), 1):
        if _FENCE.match(raw):
            in_block, last = not in_block, None
            continue
        if in_block:
            line = _strip_comment(raw)
            stripped = line.strip()
            if last is not None and raw[:1].isspace() and stripped[:1] in ("[", "-"):
                last = Command(last.page, last.line, f"{last.text} {stripped}", False)
                out[-1] = last
                continue
            last = None
            for segment in line.split("&&"):
                part = _heli_part(segment)
                if part is not None:
                    last = Command(path.name, n, part, False)
                    out.append(last)
            continue
        for span in _INLINE.findall(raw):
            if span.startswith(("heli ", "scripts/heli ")):
                out.append(Command(path.name, n, _heli_part(span), True))
    return out


# -- the synopsis grammar ----------------------------------------------------------------------
def _tokens(text: str) -> list[str]:
    """Words, quotes kept together, with ``[`` and ``]`` as tokens where they open or close an optional part.  A
    ``[`` inside a word (``k1=[1,2]``) is the value's own, and so is the ``]`` that closes it."""
    out, word, quote, depth, literal = [], "", None, 0, 0
    for c in text:
        if quote:
            if c == quote:
                quote = None
            else:
                word += c
        elif c in "\"'":
            quote = c
            word += ""  # an empty quoted word is still a word
        elif c.isspace():
            if word:
                out.append(word)
            word, literal = "", 0
        elif c == "[" and not word:
            out.append("[")
            depth += 1
        elif c == "[":
            word += c
            literal += 1
        elif c == "]" and literal:
            word += c
            literal -= 1
        elif c == "]" and depth:
            if word:
                out.append(word)
            word = ""
            out.append("]")
            depth -= 1
        else:
            word += c
    if word:
        out.append(word)
    return out


def _tree(tokens: list[str]) -> list:
    """Nested lists: a word is a str, an optional part a list."""
    stack: list[list] = [[]]
    for t in tokens:
        if t == "[":
            stack.append([])
        elif t == "]":
            part = _alternation(stack.pop())
            stack[-1].append(part)
        else:
            stack[-1].append(t)
    while len(stack) > 1:  # an unclosed part: closed at the end
        part = _alternation(stack.pop())
        stack[-1].append(part)
    return stack[0]


class _OneOf(list):
    """``[--workers N | --scheduler URL]``: sequences of which one is taken."""


def _alternation(part: list) -> list:
    """An optional part; with ``|`` words in it, a :class:`_OneOf` of the sequences between them."""
    if "|" not in part:
        return part
    seqs, cur = [], []
    for t in part:
        if t == "|":
            seqs.append(cur)
            cur = []
        else:
            cur.append(t)
    return _OneOf(seqs + [cur])


def _alternatives(word: str) -> list[str]:
    """``1|2``, ``irlc|annc``, ``--lockstep|--realtime``: the alternatives of a word (one, if it has none)."""
    if "|" in word and (not word.startswith("-") or re.fullmatch(r"--[\w-]+(\|--[\w-]+)+", word)):
        return word.split("|")
    return [word]


def _variants(seq: list) -> tuple[list[list[str]], list[str]]:
    """The argument lists a sequence stands for, and its fullest one: every optional part out (the least), every
    optional part in (the fullest), then each other variant of each item in turn with the rest at their fullest."""
    items: list[tuple[list[list[str]], list[str]]] = []  # per item: (its variants, its fullest)
    for item in seq:
        if isinstance(item, _OneOf):
            each = [_variants(seq) for seq in item]
            items.append(([[]] + [v for inner, _ in each for v in inner], each[0][1]))
        elif isinstance(item, list):
            inner, full = _variants(item)
            items.append(([[]] + inner, full))
        elif item in ("...", "…"):
            items.append(([[]], []))
        else:
            alts = [[a] for a in _alternatives(item)]
            items.append((alts, alts[0]))
    least = sum((v[0] for v, _ in items), [])
    fullest = sum((f for _, f in items), [])
    out = [least, fullest]
    for i, (variants, full) in enumerate(items):
        for v in variants:
            if v != full:
                out.append(sum((f for _, f in items[:i]), []) + v + sum((f for _, f in items[i + 1:]), []))
    unique = list(dict.fromkeys(tuple(o) for o in out))
    return [list(o) for o in unique], fullest


def expand(cmd: Command, values: dict[str, str]) -> list[list[str]]:
    """The argument lists (without ``heli``) that ``cmd`` stands for, placeholders replaced through ``values``
    (a whole word, or the upper-case tail of one such as ``heli_controller.PARAM=VALUE``)."""
    lists, _ = _variants(_tree(_tokens(cmd.text))[1:])
    return [[_value(w, values, cmd) for w in argv] for argv in lists]


def _value(word: str, values: dict[str, str], cmd: Command) -> str:
    if word in values:
        return values[word]
    for key, v in values.items():  # NAME.PARAM=VALUE, --x=VALUE
        if key.startswith(("PARAM=", "NAME=")) and word.endswith(key):
            return word[: -len(key)] + v
    if re.fullmatch(r"[A-Z][A-Z0-9_]*(\.[a-z]+)?", word) or re.fullmatch(r"<[^>]+>", word):
        raise UnknownPlaceholder(f"{cmd.where()}: no value for the placeholder {word!r} (tests/doc_commands.py)")
    return word
