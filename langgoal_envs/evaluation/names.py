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
  repeated spaces, and hold at least one letter or digit. Its words (runs of
  letters, digits and marks) must each be in one script, as UTS #39's "highly
  restrictive" level allows (:func:`script_problem`; Japanese, Chinese with
  Bopomofo and Korean may mix with Latin and Han), and beside a Latin word no
  word of another script may read as Latin letters (Cyrillic ``АСЕ`` beside
  ``DQN``). So a lookalike is refused before the name it imitates exists: an
  entry cannot squat ``АCTRCE-PPO`` (Cyrillic ``А``) ahead of the real one.
  Scripts come from Unicode's ``Scripts.txt`` (version :data:`SCRIPTS_VERSION`,
  shipped unchanged beside ``confusables.txt``, checked against
  :data:`SCRIPTS_SHA256`).
* :func:`confusable` says when two names would pass for one another: the same
  letters and digits up to case, spacing and punctuation (:func:`fold`), or the
  same :func:`lookalike_key`. That key starts from the UTS #39 :func:`skeleton`
  computed from Unicode's own ``confusables.txt`` (version
  :data:`CONFUSABLES_VERSION`, shipped unchanged in ``langgoal_envs/data/unicode/``
  with its licence and checked against :data:`CONFUSABLES_SHA256` when read), so
  Lisu ``ꓓ``, Cherokee ``Ꭺ``, Coptic ``ⲟ``, ``Ʒ`` (for ``3``) and ``ǀ`` (for ``l``)
  reduce like the Latin letters they copy. (The data file, not the PyPI package
  ``confusable-homoglyphs``: that package keeps each pair both ways and so loses
  which side is the prototype, which a skeleton needs; 1,478 prototypes of the
  data have a single source.) NFD is the running Python's; a character newer than
  its Unicode version is unassigned there and refused by :func:`name_problem`
  anyway. What the key adds beyond UTS #39, and
  why: a skeleton is case-sensitive and keeps marks, while a reader of the page
  sees neither case nor a small stroke as a different name. So the key also folds
  case, reads a Latin letter whose Unicode name is a variant of a base letter
  (``LATIN SMALL LETTER O WITH STROKE`` ``ø``, ``... D WITH STROKE`` ``đ``,
  ``LATIN LETTER SMALL CAPITAL R`` ``ʀ``; :data:`LATIN_VARIANT`) as that base letter
  (the small capitals ``ʀ ᴀ ʟ ᴇ`` and the letters with a stroke or hook are not in
  ``confusables.txt``), drops every mark (accents, and the overlays the data maps
  ``ø`` ``đ`` ``ɱ`` to: ``o̸``, ``d̵``, ``rn̦``), keeps letters and digits only, and
  reads the pairs of :data:`LOOKALIKE_PAIRS` as the letter they pass for. Case
  folding can make a character the data maps again (``0`` -> ``O`` -> ``o``), so the
  steps repeat until nothing changes.
* :func:`slug` makes the file name of an entry: the name's letters, digits and
  marks in any script (NFKC, lower case), words joined by ``-``. Equal slugs
  imply equal :func:`fold`, so two names that are not :func:`confusable` never
  share a slug; a slug over :data:`MAX_SLUG` characters is cut and ends in
  8 hex digits of the full slug's SHA-256, so long names stay apart too.
"""

from __future__ import annotations

import bisect
import hashlib
import re
import unicodedata
from functools import cache
from importlib import resources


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
#: Unicode's confusables data shipped with the package (``langgoal_envs/data/unicode/confusables.txt``):
#: its version and the SHA-256 of the file as Unicode publishes it.
CONFUSABLES_VERSION = "17.0.0"
CONFUSABLES_SHA256 = "091c7f82fc39ef208faf8f94d29c244de99254675e09de163160c810d13ef22a"
#: Unicode's Scripts.txt shipped with the package (``langgoal_envs/data/unicode/Scripts.txt``, as Debian's
#: unicode-data package carries it): its version and SHA-256. Newer than the Unicode of Python 3.11 (14.0).
SCRIPTS_VERSION = "15.0.0"
SCRIPTS_SHA256 = "cca85d830f46aece2e7c1459ef1249993dca8f2e46d51e869255be140d7ea4b0"
#: Scripts every script may sit beside (digits, punctuation, combining marks).
SHARED_SCRIPTS = frozenset({"Common", "Inherited"})
#: Script sets one word may mix (UTS #39 "highly restrictive"): Japanese, Chinese with Bopomofo, Korean.
MIXABLE_SCRIPTS: tuple[frozenset[str], ...] = (frozenset({"Latin", "Han", "Hiragana", "Katakana"}),
                                               frozenset({"Latin", "Han", "Bopomofo"}),
                                               frozenset({"Latin", "Han", "Hangul"}))
#: Unicode names of Latin letters that read as a base letter: small capitals and letters "WITH" a stroke,
#: hook, tail, ... (those with a separate accent decompose and lose it as a mark). Group 1 is the letter.
LATIN_VARIANT = re.compile(r"LATIN (?:SMALL |CAPITAL )?LETTER (?:SMALL CAPITAL )?([A-Z])(?: WITH .+)?")
#: Letter pairs that pass for one letter in the sans-serif fonts pages use (``confusables.txt``'s own
#: ``m`` -> ``rn`` is in the skeleton already); applied to the folded key.
LOOKALIKE_PAIRS: tuple[tuple[str, str], ...] = (("vv", "w"), ("cl", "d"))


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
    return script_problem(name)


@cache
def _script_table() -> tuple[list[int], list[int], list[str]]:
    raw = (resources.files("langgoal_envs") / "data" / "unicode" / "Scripts.txt").read_bytes()
    digest = hashlib.sha256(raw).hexdigest()
    if digest != SCRIPTS_SHA256:
        raise RuntimeError(f"langgoal_envs/data/unicode/Scripts.txt has SHA-256 {digest}, not that of Unicode's "
                           f"{SCRIPTS_VERSION} file ({SCRIPTS_SHA256}); reinstall the package")
    ranges = []
    for line in raw.decode("utf-8").splitlines():
        fields = line.split("#", 1)[0].split(";")
        if len(fields) == 2:  # "0041..005A    ; Latin" or "00AA ; Latin"
            first, _, last = fields[0].strip().partition("..")
            ranges.append((int(first, 16), int(last or first, 16), fields[1].strip()))
    ranges.sort()
    return [r[0] for r in ranges], [r[1] for r in ranges], [r[2] for r in ranges]


def script(ch: str) -> str:
    """The Unicode script of one character (``"Latin"``, ``"Cyrillic"``, ``"Common"``, ...; ``"Unknown"`` if unlisted)."""
    starts, ends, names = _script_table()
    i = bisect.bisect_right(starts, ord(ch)) - 1
    return names[i] if i >= 0 and ord(ch) <= ends[i] else "Unknown"


def script_problem(name: str) -> str | None:
    """Which word of ``name`` mixes scripts, or reads as Latin beside Latin words (``None`` if none): see the module docstring."""
    words = re.findall(r"[^\W_]+", name)  # runs of letters, digits and marks (str's \w, less the underscore)
    scripts = [{script(ch) for ch in word} - SHARED_SCRIPTS for word in words]
    for word, found in zip(words, scripts):
        if len(found) > 1 and not any(found <= allowed for allowed in MIXABLE_SCRIPTS):
            return (f"mixes the scripts {', '.join(sorted(found))} in the word {word!r}; a word is in one script "
                    "(or Latin with Han and Japanese kana, Bopomofo or Hangul), as Unicode's UTS #39 allows")
    if any("Latin" in found for found in scripts):
        for word, found in zip(words, scripts):
            key = lookalike_key(word)
            if found and not found & {"Latin", "Han"} and key and key.isascii():
                return (f"has the {'/'.join(sorted(found))} word {word!r} beside Latin words, and it reads as the Latin "
                        f"{key!r}; write it in Latin letters, or the whole name in one script")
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


@cache
def confusables() -> dict[str, str]:
    """Unicode's confusable mappings (UTS #39 ``confusables.txt``, shipped with the package): character -> prototype.

    Raises:
        RuntimeError: the shipped file is not the one Unicode published (its SHA-256 differs).
    """
    raw = (resources.files("langgoal_envs") / "data" / "unicode" / "confusables.txt").read_bytes()
    digest = hashlib.sha256(raw).hexdigest()
    if digest != CONFUSABLES_SHA256:
        raise RuntimeError(f"langgoal_envs/data/unicode/confusables.txt has SHA-256 {digest}, not that of Unicode's "
                           f"{CONFUSABLES_VERSION} file ({CONFUSABLES_SHA256}); reinstall the package")
    table = {}
    for line in raw.decode("utf-8").splitlines():
        fields = line.split("#", 1)[0].split(";")
        if len(fields) >= 3:  # "source ; target ; MA": one code point, then a sequence of them (hex)
            table[chr(int(fields[0], 16))] = "".join(chr(int(cp, 16)) for cp in fields[1].split())
    return table


def skeleton(text: str) -> str:
    """The UTS #39 skeleton of ``text``: NFD, each character replaced by its :func:`confusables` prototype, NFD again."""
    table = confusables()
    return unicodedata.normalize("NFD", "".join(table.get(ch, ch) for ch in unicodedata.normalize("NFD", text)))


def _base_letter(ch: str) -> str:
    match = LATIN_VARIANT.fullmatch(unicodedata.name(ch, ""))
    return match.group(1).lower() if match else ch


def lookalike_key(name: str) -> str:
    """What ``name`` reduces to as a reader sees it: its :func:`skeleton`, case-folded, Latin variants read as
    their base letter, marks and everything but letters and digits dropped (see the module docstring)."""
    text = skeleton(name)
    for _ in range(8):  # a fixed point after one or two rounds in practice
        step = skeleton("".join(_base_letter(ch) for ch in text.casefold()))
        if step == text:
            break
        text = step
    key = "".join(ch for ch in text if unicodedata.category(ch)[0] in "LN")
    for pair, single in LOOKALIKE_PAIRS:
        key = key.replace(pair, single)
    return key


def confusable(a: str, b: str) -> bool:
    """Whether names ``a`` and ``b`` would pass for one another (see the module docstring)."""
    return fold(a) == fold(b) or lookalike_key(a) == lookalike_key(b)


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
