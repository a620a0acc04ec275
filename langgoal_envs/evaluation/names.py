"""Untrusted text on the leaderboard: what it may contain, when two agent names are one, and file-name slugs.

Submissions are untrusted, and a name is what a reader trusts first. So:

* :func:`text_problem` refuses what no shown text needs: lone UTF-16
  surrogates (not text: ``json.loads`` makes them from ``"\\ud800"``), control
  characters, line and paragraph separators, and bidirectional controls
  (which reorder what a reader sees). ``strict`` text (names, authors,
  encoders) also refuses every invisible character: format characters
  (zero-width space and joiners, soft hyphen, BOM, ...), the other
  *default-ignorable* code points of Unicode (:data:`INVISIBLE`), private-use
  and unassigned code points.
* :func:`name_problem` adds, for agent names: the name must already be in
  Unicode NFKC form (so fullwidth ``ｏｒａｃｌｅ`` or the ligature ``ﬁ`` are
  refused with their NFKC form named, not silently rewritten: the store keeps
  files byte for byte), start and end with a visible character, have no
  repeated spaces, and hold at least one letter or digit.
* :func:`confusable` says when two names would pass for one another: the same
  letters and digits up to case, spacing and punctuation (:func:`fold`), or the
  same :func:`skeleton`, a reduction in the manner of Unicode's UTS #39 built
  from :mod:`unicodedata` (NFKC, accents removed) and the small
  :data:`LOOKALIKES` table (Cyrillic, Greek and Armenian letters that look
  like Latin ones, ``0``/``O``, ``1``/``l``/``I``, ``rn``/``m``). The table is
  deliberately small and documented; UTS #39's full ``confusables.txt`` is not
  in the standard library, and no well-kept package offers a skeleton.
* :func:`slug` makes the file name of an entry: the name's letters, digits and
  marks in any script (NFKC, lower case), words joined by ``-``. Equal slugs
  imply equal :func:`fold`, so two names that are not :func:`confusable` never
  share a slug; a slug over :data:`MAX_SLUG` characters is cut and ends in
  8 hex digits of the full slug's SHA-256, so long names stay apart too.
"""

from __future__ import annotations

import hashlib
import unicodedata

#: Longest slug (characters) before it is cut and a hash appended.
MAX_SLUG = 64
#: Bidirectional controls (embeddings, overrides, isolates, marks): they reorder the text a reader sees.
BIDI_CONTROLS = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
#: Default-ignorable code points that are not format (Cf) or unassigned characters, from Unicode's
#: DerivedCoreProperties.txt (Default_Ignorable_Code_Point): rendered as nothing, though some are letters.
INVISIBLE = frozenset(
    "\u034f\u115f\u1160\u17b4\u17b5\u180b\u180c\u180d\u180f\u3164\uffa0"
    + "".join(chr(c) for c in range(0xFE00, 0xFE10))  # variation selectors
    + "".join(chr(c) for c in range(0xE0100, 0xE01F0))  # variation selectors supplement
)
#: Look-alikes (from UTS #39's confusables.txt): character -> the Latin letter or digit it passes for.
#: Upper and lower case are listed apiece, since a skeleton maps before it folds case.
LOOKALIKES: dict[str, str] = {
    # Cyrillic
    "а": "a", "А": "A", "В": "B", "в": "B", "е": "e", "Е": "E", "һ": "h", "Һ": "H", "Н": "H", "н": "H",
    "і": "i", "І": "l", "ј": "j", "Ј": "J", "К": "K", "к": "K", "М": "M", "м": "M", "о": "o", "О": "O",
    "р": "p", "Р": "P", "с": "c", "С": "C", "ѕ": "s", "Ѕ": "S", "Т": "T", "т": "T", "у": "y", "У": "Y",
    "Ү": "Y", "ү": "y", "х": "x", "Х": "X", "ԁ": "d", "ԛ": "q", "Ԛ": "Q", "ԝ": "w", "Ԝ": "W", "ӏ": "l",
    "Ӏ": "l", "г": "r", "п": "n", "З": "3", "з": "3", "б": "6", "Ь": "b", "ь": "b",
    # Greek
    "Α": "A", "α": "a", "Β": "B", "β": "B", "Ε": "E", "Ζ": "Z", "Η": "H", "η": "n", "Ι": "l", "ι": "i",
    "Κ": "K", "κ": "k", "Μ": "M", "Ν": "N", "ν": "v", "Ο": "O", "ο": "o", "Ρ": "P", "ρ": "p", "Τ": "T",
    "Υ": "Y", "υ": "u", "Χ": "X", "χ": "x", "ϲ": "c", "Ϲ": "C", "ϳ": "j", "γ": "y",
    # Armenian
    "օ": "o", "Օ": "O", "ս": "u", "Ս": "U", "ո": "n", "հ": "h", "ց": "g", "զ": "q", "Լ": "L",
    # Latin letters that pass for others
    "ı": "i", "ɑ": "a", "ɡ": "g", "ɩ": "i", "ꞵ": "B",
    # digits and capitals that pass for one another
    "0": "O", "1": "l", "I": "l", "|": "l",
}
#: Letter pairs that pass for one letter (after case folding).
LOOKALIKE_PAIRS: tuple[tuple[str, str], ...] = (("rn", "m"), ("vv", "w"), ("cl", "d"))


def _describe(ch: str) -> str:
    return f"U+{ord(ch):04X} {unicodedata.name(ch, 'unnamed')}"


def text_problem(text: str, *, strict: bool = True) -> str | None:
    """What makes ``text`` unfit to be shown (``None`` if nothing): see the module docstring."""
    for i, ch in enumerate(text):
        cat = unicodedata.category(ch)
        if cat == "Cs":
            return (f"holds the lone UTF-16 surrogate {ch!r} at position {i}, which is not text and cannot be written "
                    "as UTF-8; send the character itself or its surrogate pair")
        if cat == "Cc":
            return f"contains control characters ({_describe(ch)} at position {i})"
        if cat in ("Zl", "Zp"):
            return f"contains {_describe(ch)} at position {i}; text is one line"
        if ch in BIDI_CONTROLS:
            return f"contains the bidirectional control {_describe(ch)} at position {i}, which reorders what a reader sees"
        if strict and (cat in ("Cf", "Co", "Cn") or ch in INVISIBLE):
            kind = {"Co": "private-use", "Cn": "unassigned"}.get(cat, "invisible")
            return f"contains the {kind} character {_describe(ch)} at position {i}; only visible characters are allowed"
    return None


def name_problem(name: str) -> str | None:
    """What makes ``name`` unfit as an agent name (``None`` if nothing): :func:`text_problem` and the name rules."""
    problem = text_problem(name, strict=True)
    if problem:
        return problem
    normal = unicodedata.normalize("NFKC", name)
    if normal != name:
        return f"is not in Unicode NFKC form (compatibility characters such as fullwidth letters or ligatures); write {normal!r}"
    if name != name.strip() or "  " in name:
        return f"has leading, trailing or repeated spaces; write {' '.join(name.split())!r}"
    if not fold(name):
        return "has no letter or digit"
    return None


def _words(text: str) -> list[str]:
    """Runs of letters, digits and marks of ``text`` after NFKC and case folding (anything else separates)."""
    folded = unicodedata.normalize("NFKC", unicodedata.normalize("NFKC", text).casefold())
    words, word = [], []
    for ch in folded:
        if unicodedata.category(ch)[0] in "LNM":
            word.append(ch)
        elif word:
            words.append("".join(word))
            word = []
    if word:
        words.append("".join(word))
    return words


def fold(name: str) -> str:
    """The letters, digits and marks of ``name`` (NFKC, case-folded): names equal here differ only in case, spacing, punctuation."""
    return "".join(_words(name))


def skeleton(name: str) -> str:
    """A look-alike reduction of ``name``: NFKC, accents dropped, :data:`LOOKALIKES` mapped, case folded, letters and digits only."""
    decomposed = unicodedata.normalize("NFD", unicodedata.normalize("NFKC", name))
    plain = "".join(LOOKALIKES.get(ch, ch) for ch in decomposed if unicodedata.category(ch)[0] != "M")
    out = "".join(LOOKALIKES.get(ch, ch) for ch in plain.casefold() if unicodedata.category(ch)[0] in "LN")
    for pair, single in LOOKALIKE_PAIRS:
        out = out.replace(pair, single)
    return out.casefold()


def confusable(a: str, b: str) -> bool:
    """Whether names ``a`` and ``b`` would pass for one another on the page (see the module docstring)."""
    return fold(a) == fold(b) or skeleton(a) == skeleton(b)


def slug(text: str) -> str:
    """File-name-safe, readable slug (``LangGoal/KGW-Single-v0`` -> ``kgw-single-v0``; any script kept, lower case)."""
    text = text.split("/", 1)[-1] if text.startswith("LangGoal/") else text
    out = "-".join(_words(text))
    if not out:
        return "agent"
    if len(out) > MAX_SLUG or len(out.encode()) > 200:  # file names are at most 255 bytes
        tag = hashlib.sha256(out.encode()).hexdigest()[:8]
        cut = out[: MAX_SLUG - len(tag) - 1]
        while len(cut.encode()) > 190:
            cut = cut[:-1]
        out = f"{cut.rstrip('-')}-{tag}"
    return out
