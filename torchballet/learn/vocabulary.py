"""The MDL vocabulary: the exact minimum-description-length set of words.

Second step of learning (Zhao, Wang & Shum, Sec. 3.2): the symbol sentences are
parsed into *words*, the candidate motion primitives.  A vocabulary ``V`` with a
parse of every sentence costs

    DL = sum_{w in V} |w|  -  sum_i c_i log2(c_i / M),

the lengths of the distinct words plus the ideal code length of the parses
(``c_i`` uses of word ``i``, ``M = sum_i c_i``).  Valid vocabularies are
*substring-free* (no word is a substring of another word) and parse every
sentence.

Exact search
------------
Two facts make an exact branch and bound small:

1. **Parses are unique.**  If ``V`` is substring-free (prefix-free suffices), a
   sentence has at most one parse: two parses agree until the first position at
   which their words differ, and there both words are prefixes of the same text,
   so one is a prefix (a substring) of the other.  The same holds from the right
   (suffix-free).  So the search is over vocabularies only, and the description
   length is a function of ``V``.
2. **Forced words.**  At the left end ``lo`` of a not yet parsed stretch
   ``s[lo:hi]`` (the stretch starts at a word boundary), at most one word of the
   current ``V`` is a prefix of it; if one is, it is the word there in every
   completion (any other word there would be prefix-related to it), and if none
   is, the word there is a word *not yet* in ``V``.  Likewise at the right end.

The search keeps, per sentence, the unparsed middle stretch; it strips forced
words from both ends of every stretch, and then branches at the stretch end with
the fewest options over every prefix (suffix) of the stretch that is
substring-compatible with ``V``, adding it to ``V``.  Every valid vocabulary is
reached exactly once.

Lower bound (admissible): with ``S = sum c log2 c`` the code length is
``f(c) = M log2 M - S``, which never decreases when a use is added
(``(M+1)log(M+1) - M log M >= (c+1)log(c+1) - c log c`` since ``M >= c``) and is
concave.  Each of the ``t`` remaining stretches starts with a use of a new word,
and covering the stretches takes at least ``D >= t`` more uses (a greedy count
of tokens that may not properly contain a ``V``-word occurrence), so the final
code length is at least the minimum of ``f`` over adding ``D`` uses, ``t`` of
them on new words; by concavity it is at a vertex: all ``D`` on one new word, or
``t`` on a new word and ``D - t`` on the most used word of ``V``.  The lexicon
grows by at least the number of distinct letters of the remaining stretches
that occur in no word of ``V`` (each needs a new word containing it), and by at
least the shortest option at any stretch end.  A branch is cut when this bound
reaches the best complete vocabulary found so far (the one-letter vocabulary,
always valid, is the first).
A second bound (``_Search._dp_bound``) linearises the code length per use (a
chord of ``-c log c`` and a tangent of ``M log M``) and minimises it over the
parse of every stretch by dynamic programming; a new word's occurrence count
there is counted inside the remaining stretches only (it cannot be used in the
parsed part).  Children are expanded first and visited in order of their lower
bound.

Word splits: the relaxation's weak spot is compound pieces (two or more true
words glued together, cheap because the DP ignores that their parts could then
not be words).  So the exact search also branches on the new piece that the
DP's parse uses most (at least ``_SPLIT_USES`` times): one child adds it to
``V``, the other forbids it for good (``forbidden``: no option, no DP piece).
These two children partition the vocabularies below the node, as the
stretch-end children do, so the search stays exact; in the first child every
compound containing the word is banned and the bound rises.  A forbidden set
only removes options, so forced-word propagation and all bounds stay valid.

Screening
---------
``screening=True`` applies the paper's candidate screening: a new word must occur
at least twice in the sentences (occurrences may overlap), unless it is *needed*:
it covers a symbol occurrence that no repeated substring of two or more symbols
covers.  Where nothing screened fits at a stretch end, the once-occurring words
there are allowed too, so a result always exists.  The screened mode is a
heuristic with a bounded amount of work, not a safe pruning and not an
exhaustive search (on random tiny instances the screened tree alone missed the
optimum in 15 % of the cases):

1. **Segment and repair** (always completes, ``O(letters x longest repeat)`` per
   round): every sentence is segmented by a Viterbi DP into repeated substrings
   and letters at the per-use cost ``|w| / c + log2(M / c)`` (``c``: occurrences,
   then the uses of the previous round; 8 rounds), and :func:`_repair` splits words
   at the longest other word they contain until the set is substring-free.  A
   split keeps every parse valid, so the result is always a valid vocabulary of
   screened words; it is the incumbent.  It tends to end near the one-letter
   vocabulary plus a few frequent bigrams (one short word inside many long ones
   splits them all).
2. **Guided dive** of the branch and bound: at every node the best-bound child
   among the first ``_DIVE_K`` options in value order, backtracking only when all
   of them fail, then best-bound branch and bound on what is left of a node
   budget of ``_DIVE_WORK / letters`` (between ``_DIVE_MIN`` and ``_DIVE_MAX``).
   The DP bound of the screened search runs vectorised (numpy) over the screened
   pieces only (substrings occurring at least twice, and letters; all pieces
   where those cannot cover a stretch).  Where that budget is below the expected
   dive depth (``_DIVE_K`` nodes per ``_DIVE_WORD`` letters) the dive is skipped:
   at about 1,000 letters (the paper's 20 sentences) dives dead-end and thrash,
   so the result there is the segment-and-repair vocabulary.  ``complete`` is
   ``True`` only when the screened tree was exhausted within the budget; its
   pruning uses the screened-pieces bound, which is not a lower bound on
   vocabularies with once-occurring words, so even then the result can miss
   the best screened vocabulary (CMU 05: 825.3 here, 816.1 with the bound over
   all pieces).

With ``screening=False`` the screened heuristic and the whole-sentence vocabulary
(valid when no sentence contains another) only supply the first incumbent, which
keeps the result exact; at the paper's scale the sentences themselves are a far
better incumbent than any short search finds (the lexicon costs one unit per
letter, the code about log2(M / c) bits per use).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from torchballet.errors import ConfigError, ValueRangeError

__all__ = [
    "Vocabulary",
    "description_length",
    "is_valid_vocabulary",
    "parse_sentence",
    "mdl_vocabulary",
]

_EPS = 1e-9
_DIVE_NODES = 500  # node budget of each limited-discrepancy dive of the exact search
_DIVE_K = 3  # screened dive: best-bound child among the next 3 options
_DIVE_WORK = 80_000  # screened dive: node budget times letters
_DIVE_MIN, _DIVE_MAX = 50, 600  # screened dive: node budget range
_DIVE_WORD = 10  # screened dive: expected letters per word (depth estimate)
_GREEDY_NODES = 200  # node budget of the greedy descent (kept for the benchmark)
_SPLIT_USES = 3  # exact search: split on a DP piece used at least this often


@dataclass(frozen=True)
class Vocabulary:
    """Result of :func:`mdl_vocabulary`.

    Attributes:
        words: the distinct words, in order of first use in the parses.
        parses: one list of words per sentence, concatenating exactly to it.
        description_length: ``sum |w| - sum_i c_i log2(c_i / M)`` in bits/symbols.
        nodes: number of search nodes expanded (a measure of the work done).
        complete: ``True`` when the search ran to the end (no node or time limit
            hit): then, without screening, ``description_length`` is the global
            optimum; with screening, ``True`` only when the screened search tree
            was exhausted (under its heuristic bound) within its own node budget.
    """

    words: list[str]
    parses: list[list[str]]
    description_length: float
    nodes: int = 0
    complete: bool = True


def _xlog2x(c: float) -> float:
    return c * math.log2(c) if c > 0 else 0.0


def description_length(parses: Sequence[Sequence[str]]) -> float:
    """Description length of parses with the vocabulary of their distinct words.

    Args:
        parses: one sequence of words per sentence.

    Returns:
        ``sum_{distinct w} |w| - sum_i c_i log2(c_i / M)``.

    Example:
        >>> description_length([["ab", "ab"], ["ab"]])
        2.0
    """
    counts = Counter(w for p in parses for w in p)
    total = sum(counts.values())
    lexicon = sum(len(w) for w in counts)
    code = _xlog2x(total) - sum(_xlog2x(c) for c in counts.values())
    return float(lexicon + code)


def _substring_free(words: Sequence[str]) -> bool:
    ws = sorted(set(words), key=len)
    for i, a in enumerate(ws):
        for b in ws[i + 1 :]:
            if a in b:
                return False
    return True


def parse_sentence(sentence: str, words: Sequence[str]) -> list[str] | None:
    """The parse of ``sentence`` into ``words`` if it exists (unique when substring-free).

    Args:
        sentence: the text to parse.
        words: a substring-free vocabulary.

    Returns:
        The list of words, or ``None`` if the sentence cannot be parsed.
    """
    by_first: dict[str, list[str]] = {}
    for w in set(words):
        if w:
            by_first.setdefault(w[0], []).append(w)
    out: list[str] = []
    pos = 0
    while pos < len(sentence):
        hit = None
        for w in by_first.get(sentence[pos], ()):
            if sentence.startswith(w, pos):
                hit = w
                break
        if hit is None:
            return None
        out.append(hit)
        pos += len(hit)
    return out


def is_valid_vocabulary(words: Sequence[str], sentences: Sequence[str]) -> bool:
    """Whether ``words`` is substring-free, has no empty word, and parses every sentence.

    Args:
        words: the candidate vocabulary.
        sentences: the sentences.

    Returns:
        ``True`` when the vocabulary is valid for the sentences.
    """
    if any(not isinstance(w, str) or not w for w in words):
        return False
    if not _substring_free(words):
        return False
    return all(parse_sentence(s, words) is not None for s in sentences)


def _repair(parses: list[list[str]]) -> list[list[str]]:
    """Split words until no word is a substring of another (parses stay valid)."""
    parses = [list(p) for p in parses]
    while True:
        words = {w for p in parses for w in p}
        split: dict[str, list[str]] = {}
        for b in words:
            n = len(b)
            hit = None
            for ln in range(n - 1, 0, -1):
                for i in range(n - ln + 1):
                    if b[i : i + ln] in words:
                        hit = (i, ln)
                        break
                if hit:
                    break
            if hit:
                i, ln = hit
                split[b] = [x for x in (b[:i], b[i : i + ln], b[i + ln :]) if x]
        if not split:
            return parses
        parses = [[x for w in p for x in split.get(w, [w])] for p in parses]


def _check_sentences(sentences: object) -> list[str]:
    if isinstance(sentences, str) or not isinstance(sentences, (list, tuple)):
        raise ConfigError(f"sentences must be a list of str, got {type(sentences).__name__}")
    if len(sentences) == 0:
        raise ConfigError("sentences is empty: need at least one non-empty sentence")
    for i, s in enumerate(sentences):
        if not isinstance(s, str):
            raise ConfigError(f"sentences[{i}] must be a str, got {type(s).__name__}")
        if not s:
            raise ValueRangeError(f"sentences[{i}] is empty: every sentence needs >= 1 symbol")
    return list(sentences)


_LOG2E = math.log2(math.e)


# Per stretch for the DP bound: its length, the V-word occurrences ending at each
# offset as (start offset, cost), and the admissible new pieces ending at each
# offset as (start offset, cost); costs exclude the per-use constant log2(m0 e).
_StretchDP = tuple[int, dict[int, list[tuple[int, float]]], list[list[tuple[int, float, int]]]]


class _Node(NamedTuple):
    """A search node after propagation: what is parsed, and where to branch."""

    V: list[str]
    sub_v: frozenset[str]
    counts: dict[str, int]
    M: int
    S: float
    lex: int
    stretches: list[tuple[int, int, int]]
    options: list[str]
    lower_bound: float
    forbidden: frozenset[str]
    split_word: str | None


def _first_occurrence_end(occ: Sequence[tuple[int, int, Any]], lo: int, n: int) -> list[int]:
    """Smallest occurrence end at or after each position of a stretch.

    ``e[j]`` is the smallest end (relative to ``lo``) of an occurrence in ``occ``
    starting at or after ``lo + j``, ``n + 1`` when there is none; ``len(e) == n + 1``.
    """
    e_min = [n + 1] * (n + 1)
    for a, b, _ in occ:
        if b - lo < e_min[a - lo]:
            e_min[a - lo] = b - lo
    for j in range(n - 1, -1, -1):
        if e_min[j + 1] < e_min[j]:
            e_min[j] = e_min[j + 1]
    return e_min


class _Search:
    """Branch and bound over substring-free vocabularies (see the module docstring)."""

    def __init__(
        self,
        sentences: list[str],
        screening: bool,
        node_limit: int | None,
        incumbent: list[str] | None = None,
        time_limit: float | None = None,
        split_uses: int | None = None,
    ) -> None:
        self.sentences = sentences
        self.split_uses = split_uses
        self.node_limit = node_limit
        self.deadline = None if time_limit is None else time.perf_counter() + time_limit
        self.stopped = False
        self.nodes = 0
        self.leaves = 0
        self._pass_end: int | None = None
        self.exhausted = False
        text_counts: Counter[str] = Counter()
        for s in sentences:
            text_counts.update(s)
        # Occurrences (overlapping) of every substring in all sentences: an upper
        # bound on the number of uses of that word in any parse.
        occ: Counter[str] = Counter()
        for s in sentences:
            n = len(s)
            for i in range(n):
                for j in range(i + 1, n + 1):
                    occ[s[i:j]] += 1
        self.occ_total: dict[str, int] = dict(occ)
        # Integer ids of all distinct substrings, and per sentence the table
        # sub_ids[sid][j][i - j - 1] = id of s[j:i] (the DP bound works on ids).
        self.word_id: dict[str, int] = {w: k for k, w in enumerate(occ)}
        self.id_len: list[int] = [len(w) for w in occ]
        self.id_word: list[str] = list(occ)
        self.sub_ids: list[list[list[int]]] = [
            [[self.word_id[s[j:i]] for i in range(j + 1, len(s) + 1)] for j in range(len(s))]
            for s in sentences
        ]
        # The same ids as arrays for the vectorised DP of the screened search:
        # sub_np[sid][p, l - 1] = id of s[p:p + l] (-1 past the end).
        width = max(len(s) for s in sentences)
        self.sub_np: list[np.ndarray] = []
        for rows in self.sub_ids:
            tab = np.full((len(rows), width), -1, dtype=np.int64)
            for p, row in enumerate(rows):
                tab[p, : len(row)] = row
            self.sub_np.append(tab)
        self.id_len_np = np.asarray(self.id_len, dtype=np.float64)
        # log2 table for occurrence counts (at most the number of letters).
        n_max = max(len(s) for s in sentences) + 1
        self._log2: list[float] = [0.0] + [
            math.log2(u) for u in range(1, 2 * n_max * len(sentences) + 2)
        ]
        # cap[sid][p]: the longest piece from p that the screened DP uses (the longest
        # repeated substring starting there, at least one letter).
        self.cap: list[list[int]] | None = None
        self.allowed: set[str] | None = None
        if screening:
            self.cap = []
            for s in sentences:
                n = len(s)
                row = []
                for p in range(n):
                    ln = 1
                    while p + ln < n and occ[s[p : p + ln + 1]] >= 2:
                        ln += 1
                    row.append(ln)
                self.cap.append(row)
            self.cap_np = [np.asarray(r, dtype=np.int64) for r in self.cap]
            self.cap_max = max(max(r) for r in self.cap)
            # A symbol occurrence is "needed" when no repeated substring of two or
            # more symbols covers it; once-occurring words covering it are kept.
            allowed = {w for w, c in occ.items() if c >= 2}
            for s in sentences:
                n = len(s)
                covered = [False] * n
                for i in range(n):
                    for j in range(i + 2, n + 1):
                        if occ[s[i:j]] < 2:
                            break
                        for k in range(i, j):
                            covered[k] = True
                for i in range(n):
                    for j in range(i + 1, n + 1):
                        if not all(covered[i:j]):
                            allowed.add(s[i:j])
            self.allowed = allowed
        # Incumbent: the one-letter vocabulary is always valid.
        self.best_words: list[str] = sorted(text_counts)
        self.best_cost = description_length([list(s) for s in sentences])
        self.best_m = sum(len(s) for s in sentences)
        if incumbent is not None:
            parses = [parse_sentence(s, incumbent) for s in sentences]
            if all(p is not None for p in parses) and _substring_free(incumbent):
                ok = [p for p in parses if p is not None]
                cost = description_length(ok)
                if cost < self.best_cost:
                    self.best_cost, self.best_words = cost, list(incumbent)
                    self.best_m = sum(len(p) for p in ok)

    def offer(self, words: Sequence[str]) -> None:
        """Make ``words`` the incumbent if it is a valid vocabulary and better."""
        words = list(dict.fromkeys(words))
        parses = [parse_sentence(s, words) for s in self.sentences]
        if any(p is None for p in parses) or not _substring_free(words):
            return
        ok = [p for p in parses if p is not None]
        cost = description_length(ok)
        if cost < self.best_cost - _EPS:
            self.best_cost, self.best_words = cost, words
            self.best_m = sum(len(p) for p in ok)

    def run(self) -> None:
        regions = [(i, 0, len(s)) for i, s in enumerate(self.sentences)]
        root = self._expand([], frozenset(), {}, 0, 0.0, 0, regions, frozenset())
        if root is not None:
            # Limited-discrepancy dives first (at most one detour from the best-
            # bound child), for a good incumbent early; then the complete search.
            for k in (0, 1) if self.split_uses is None else ():
                self._pass_end = self.nodes + _DIVE_NODES
                self._search(root, k)
            self._pass_end = None
            self._search(root)
        self.exhausted = not self.stopped

    def greedy(self, node_budget: int) -> None:
        """Greedy descent: the first option at every node (the split word first if set).

        Backtracks to the next choice only where a choice leads nowhere; stops at
        the first complete vocabulary or after ``node_budget`` nodes.
        """
        regions = [(i, 0, len(s)) for i, s in enumerate(self.sentences)]
        end = self.nodes + node_budget
        root = self._expand([], frozenset(), {}, 0, 0.0, 0, regions, frozenset())
        leaves = self.leaves
        # Depth-first, options in order; (node, index of the next option to try).
        stack: list[tuple[_Node, int]] = [] if root is None else [(root, 0)]
        while stack and self.leaves == leaves and self.nodes < end and not self.stopped:
            node, k = stack.pop()
            choices = node.options if node.split_word is None else [node.split_word, *node.options]
            if k >= len(choices):
                continue
            stack.append((node, k + 1))
            w = choices[k]
            if k > 0 and w == node.split_word:
                continue
            child = self._with_word(node, w)
            if child is not None:
                stack.append((child, 0))

    def dive(self, node: _Node, k: int, end: int) -> bool:
        """Depth-first dive: at every node the best-bound child among the next ``k`` options.

        Options are tried ``k`` at a time in value order; the children of a batch
        are visited best lower bound first, and the next batch is tried only when
        all of them fail (backtracking).  Stops at the first leaf (returns
        ``True``; the leaf became the incumbent if it is better) or when
        ``self.nodes`` reaches ``end``.
        """
        leaves = self.leaves
        opts = node.options
        for start in range(0, len(opts), k):
            children = []
            for w in opts[start : start + k]:
                child = self._with_word(node, w)
                if self.leaves > leaves:
                    return True
                if child is not None:
                    children.append(child)
            children.sort(key=lambda c: c.lower_bound)
            for child in children:
                if self.dive(child, k, end):
                    return True
                if self.nodes >= end or self.stopped:
                    return False
        return False

    def segment_and_repair(self, rounds: int = 8) -> list[list[str]]:
        """A valid vocabulary without search: Viterbi segmentation, then word splits.

        Each sentence is segmented by dynamic programming into candidate pieces
        (with screening: substrings occurring at least twice, and letters) at a
        per-use cost ``|w| / c + log2(M / c)``; ``c`` is the number of occurrences
        in the first round and the number of uses of the previous round later.
        :func:`_repair` then splits words until the set is substring-free, which
        keeps every parse valid.  Returns the parses of the best round.
        """
        sents = self.sentences
        occ = self.occ_total
        id_word = self.id_word
        cap = self.cap
        counts: Counter[str] | None = None
        best: list[list[str]] = [list(s) for s in sents]
        best_dl = description_length(best)
        m0 = max(sum(len(s) for s in sents) / 3.0, 1.0)
        for _ in range(rounds):
            m = m0 if counts is None else float(sum(counts.values()))
            raw: list[list[str]] = []
            for sid, s in enumerate(sents):
                n = len(s)
                rows = self.sub_ids[sid]
                dp = [0.0] + [math.inf] * n
                back = [0] * (n + 1)
                for j in range(n):
                    base = dp[j]
                    row = rows[j]
                    top = n - j if cap is None else cap[sid][j]
                    for ln in range(1, top + 1):
                        w = id_word[row[ln - 1]]
                        c = occ[w] if counts is None else counts.get(w, 0)
                        cost = ln / c + math.log2(m / c) if c else ln + math.log2(m)
                        if base + cost < dp[j + ln]:
                            dp[j + ln] = base + cost
                            back[j + ln] = j
                pieces = []
                i = n
                while i > 0:
                    pieces.append(s[back[i] : i])
                    i = back[i]
                raw.append(pieces[::-1])
            counts = Counter(w for p in raw for w in p)
            parses = _repair(raw)
            dl = description_length(parses)
            if dl < best_dl - _EPS:
                best, best_dl = parses, dl
        return best

    def _with_word(self, node: _Node, w: str) -> _Node | None:
        """The child of ``node`` whose vocabulary also holds ``w`` (None if pruned)."""
        counts_w = dict(node.counts)
        counts_w[w] = 0
        subs = {w[i:j] for i in range(len(w)) for j in range(i + 1, len(w) + 1)}
        return self._expand(
            [*node.V, w],
            node.sub_v | subs,
            counts_w,
            node.M,
            node.S,
            node.lex + len(w),
            node.stretches,
            node.forbidden,
        )

    def _search(self, node: _Node, discrepancies: int | None = None) -> None:
        """Expand every child, then visit them best lower bound first.

        With ``discrepancies`` set, only the best child is followed, except for at
        most that many detours to its siblings on the way down (a dive).
        """
        if self._pass_end is not None and self.nodes > self._pass_end:
            return
        children = []
        split = node.split_word
        # Either a binary split on a word the DP bound uses a lot (in V / never in
        # V), or one child per option at the stretch end with the fewest options.
        # Both partition the vocabularies below the node.
        for w in node.options if split is None else [split]:
            child = self._with_word(node, w)
            if child is not None:
                children.append(child)
        if split is not None:
            child = self._expand(
                node.V,
                node.sub_v,
                node.counts,
                node.M,
                node.S,
                node.lex,
                node.stretches,
                node.forbidden | {split},
            )
            if child is not None:
                children.append(child)
        children.sort(key=lambda c: c.lower_bound)
        for i, child in enumerate(children):
            if child.lower_bound >= self.best_cost - _EPS:
                break
            if discrepancies is None:
                self._search(child)
            elif i == 0:
                self._search(child, discrepancies)
            elif discrepancies > 0:
                self._search(child, discrepancies - 1)
            else:
                break

    def _expand(
        self,
        V: list[str],
        sub_v: frozenset[str],
        counts: dict[str, int],
        M: int,
        S: float,
        lex: int,
        regions: list[tuple[int, int, int]],
        forbidden: frozenset[str],
    ) -> _Node | None:
        """Propagate forced words, then bound; ``None`` for leaves and cut nodes."""
        self.nodes += 1
        if self.stopped or (self.node_limit is not None and self.nodes > self.node_limit):
            self.stopped = True
            return None
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.stopped = True
            return None
        sents = self.sentences
        # Strip forced words from both ends of every stretch (at most one fits).
        stretches: list[tuple[int, int, int]] = []
        counts = dict(counts)
        for sid, lo, hi in regions:
            s = sents[sid]
            changed = True
            while changed and lo < hi:
                changed = False
                for v in V:
                    if s.startswith(v, lo, hi):
                        c = counts[v]
                        S += _xlog2x(c + 1) - _xlog2x(c)
                        counts[v] = c + 1
                        M += 1
                        lo += len(v)
                        changed = True
                        break
                if lo >= hi:
                    break
                for v in V:
                    if s.endswith(v, lo, hi):
                        c = counts[v]
                        S += _xlog2x(c + 1) - _xlog2x(c)
                        counts[v] = c + 1
                        M += 1
                        hi -= len(v)
                        changed = True
                        break
            if lo < hi:
                stretches.append((sid, lo, hi))
        if not stretches:
            self.leaves += 1
            cost = lex + _xlog2x(M) - S
            if cost < self.best_cost - _EPS:
                self.best_cost = cost
                self.best_words = list(V)
                self.best_m = M
            return None
        # Options at every stretch end, and the data of the lower bounds.
        allowed = self.allowed
        t = len(stretches)
        n_tokens_lb = 0
        best_opts: list[str] | None = None
        best_n = 1 << 30
        min_len_lb = 1
        r_letters: set[str] = set()
        occs: list[list[tuple[int, int, str]]] = []
        for sid, lo, hi in stretches:
            s = sents[sid]
            r_letters.update(s[lo:hi])
            occ: list[tuple[int, int, str]] = []  # V-word occurrences inside the stretch
            for v in V:
                a = s.find(v, lo, hi)
                while a >= 0:
                    occ.append((a, a + len(v), v))
                    a = s.find(v, a + 1, hi)
            occ.sort()
            occs.append(occ)
            first_end = min((b for _, b, _ in occ), default=hi + 1)
            last_start = max((a for a, _, _ in occ), default=lo - 1)
            for left in (True, False):
                # A new word may not contain a V word nor be a substring of one.
                n_max = (first_end - lo - 1) if left else (hi - last_start - 1)
                n_max = min(n_max, hi - lo)
                opts = []
                spare = []
                for ln in range(1, n_max + 1):
                    w = s[lo : lo + ln] if left else s[hi - ln : hi]
                    if w in sub_v or w in forbidden:
                        continue
                    if allowed is not None and w not in allowed:
                        spare.append(w)
                        continue
                    opts.append(w)
                if not opts:
                    # Screening keeps a once-occurring word where nothing else fits.
                    opts = spare
                if not opts:
                    return None
                min_len_lb = max(min_len_lb, len(opts[0]))
                if len(opts) < best_n:
                    best_n, best_opts = len(opts), opts
            # Fewest tokens covering the stretch when a token may not properly
            # contain a V-word occurrence (a relaxation: greedy is optimal for it).
            pos = lo
            while pos < hi:
                reach = hi
                for a, b, _ in occ:
                    if a == pos:
                        reach = min(reach, b)
                    elif a > pos:
                        reach = min(reach, b - 1)
                pos = reach
                n_tokens_lb += 1
        lex_lb = max(min_len_lb, len(r_letters - set("".join(V))))
        D = max(n_tokens_lb, t)
        # Bound 1: f(c + d) over d >= 0 with sum d = D, >= t uses on new words is
        # concave, its minimum is at a vertex (module docstring).
        tot = _xlog2x(M + D)
        code_lb = tot - S - _xlog2x(D)
        if counts:
            cmax = max(counts.values())
            code_lb = min(code_lb, tot - S + _xlog2x(cmax) - _xlog2x(cmax + D - t) - _xlog2x(t))
        bound = self.best_cost - _EPS
        lower = lex + lex_lb + code_lb
        if lower >= bound:
            return None
        # Bound 2 holds for every tangent point m0: try the incumbent's number of
        # uses, then the number of uses of the bound's own parse.
        m0 = float(max(self.best_m, 1))
        upper = dict(counts)
        for occ in occs:
            for _, _, v in occ:
                upper[v] += 1
        piece_uses: Counter[int] = Counter()
        if self.cap is not None:
            # Screened (heuristic) search: vectorised DP over screened pieces.
            tables = self._np_tables(sub_v | forbidden, stretches, occs, upper, True)
        else:
            vals = self._dp_values(sub_v | forbidden, stretches, occs, upper)
        for k in range(3):
            if self.cap is not None:
                value, n_uses = self._np_pass(m0, counts, upper, lex, tables)
                if k == 0 and value == math.inf:
                    # The screened pieces cannot cover a stretch: use all pieces.
                    tables = self._np_tables(sub_v | forbidden, stretches, occs, upper, False)
                    value, n_uses = self._np_pass(m0, counts, upper, lex, tables)
            else:
                value, n_uses = self._dp_bound(m0, counts, upper, lex, vals, piece_uses)
            lower = max(lower, value)
            if value >= bound:
                return None
            m_next = float(max(M + n_uses, 1))
            if abs(m_next - m0) < 0.5:
                break
            m0 = m_next
        assert best_opts is not None
        # Value ordering: words that would compress the remaining text most first.
        rest = [sents[sid][lo:hi] for sid, lo, hi in stretches]

        def gain(w: str) -> tuple[int, int]:
            n_occ = sum(r.count(w) for r in rest)
            return (-(n_occ - 1) * len(w), len(w))

        opts = sorted(best_opts, key=gain)
        split_word = None
        if len(opts) > 1 and piece_uses:
            wid, n_used = max(piece_uses.items(), key=lambda kv: (kv[1], self.id_len[kv[0]]))
            if self.split_uses is not None and n_used >= self.split_uses:
                split_word = self.id_word[wid]
        return _Node(V, sub_v, counts, M, S, lex, stretches, opts, lower, forbidden, split_word)

    def _dp_bound(
        self,
        m0: float,
        counts: dict[str, int],
        upper: dict[str, int],
        lex: int,
        vals: list[_StretchDP],
        piece_uses: Counter[int],
    ) -> tuple[float, int]:
        """Bound 2: per-use linear lower bound on the code length, then a DP.

        With ``U_w >= c_w`` (uses are occurrences) the chord of ``-c log c`` on
        ``[0, U_w]`` gives ``-c_w log c_w >= -c_w log U_w``, and the tangent of the
        convex ``M log M`` at any ``m0 > 0`` gives
        ``M log M >= M (log m0 + log e) - m0 log e``.  So the code length is at
        least ``sum_uses log2(m0 e / U_w) - m0 log2 e`` and a new word's length is
        at least ``sum_uses |w| / U_w``: a cost per use, minimised over the parse of
        every stretch by dynamic programming (new pieces may not contain a
        V-word occurrence nor be a substring of a V word).  A new word is used
        only inside the remaining stretches, so its ``U_w`` counts the admissible
        occurrences there (overlapping), not in the whole text.  ``piece_uses``
        is filled with the number of uses of each new piece in the DP's parse.
        """
        lm = math.log2(m0) + _LOG2E
        total = lex - m0 * _LOG2E
        for v, c in counts.items():
            if c:
                total += c * (lm - math.log2(upper[v]))
        n_uses = 0
        piece_uses.clear()
        for n, ends_v, allowed_rows in vals:
            dp = [0.0] + [math.inf] * n
            back = [0] * (n + 1)
            back_id = [-1] * (n + 1)
            for i in range(1, n + 1):
                best = math.inf
                arg = 0
                arg_id = -1
                for j, cv in ends_v.get(i, ()):
                    val = dp[j] + cv + lm
                    if val < best:
                        best, arg, arg_id = val, j, -1
                for j, base, wid in allowed_rows[i]:
                    val = dp[j] + base + lm
                    if val < best:
                        best, arg, arg_id = val, j, wid
                dp[i] = best
                back[i] = arg
                back_id[i] = arg_id
            total += dp[n]
            i = n
            while i > 0:
                n_uses += 1
                if back_id[i] >= 0:
                    piece_uses[back_id[i]] += 1
                i = back[i]
        return total, n_uses

    def _np_tables(
        self,
        banned: frozenset[str],
        stretches: list[tuple[int, int, int]],
        occs: list[list[tuple[int, int, str]]],
        upper: dict[str, int],
        screened: bool,
    ) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Vectorised :meth:`_dp_values`: per-use piece costs indexed by end and length.

        Returns ``(cost, n, width, longest)``: ``cost[r, i, l - 1]`` is the cost (less
        ``log2(m0 e)``) of the edge of length ``l`` ending at offset ``i`` of stretch
        ``r`` (``inf`` where none), ``n`` the stretch lengths.
        """
        t = len(stretches)
        ns = np.asarray([hi - lo for _, lo, hi in stretches], dtype=np.int64)
        longest = int(ns.max())
        width = longest
        if screened:
            assert self.cap is not None
            occ_len = max((b - a for occ in occs for a, b, _ in occ), default=1)
            width = min(longest, max(self.cap_max, occ_len))
        piece = np.full((t, longest, width), -1, dtype=np.int64)
        e_min = np.full((t, longest), longest + 1, dtype=np.int64)
        cap = np.full((t, longest), width, dtype=np.int64)
        for r, ((sid, lo, hi), occ) in enumerate(zip(stretches, occs)):
            n = hi - lo
            piece[r, :n] = self.sub_np[sid][lo:hi, :width]
            if screened:
                cap[r, :n] = self.cap_np[sid][lo:hi]
            if occ:
                e_min[r, :n] = _first_occurrence_end(occ, lo, n)[:n]
        ell = np.arange(1, width + 1)
        end = np.arange(longest)[None, :, None] + ell[None, None, :]
        valid = (end <= ns[:, None, None]) & (end < e_min[:, :, None])
        valid &= ell[None, None, :] <= cap[:, :, None]
        ban = np.zeros(len(self.id_len), dtype=bool)
        word_id = self.word_id
        ban[[word_id[w] for w in banned if w in word_id]] = True
        safe = np.maximum(piece, 0)
        valid &= (piece >= 0) & ~ban[safe]
        ids = piece[valid]
        u_new = np.bincount(ids, minlength=len(self.id_len)).astype(np.float64)
        u = u_new[ids]
        base = np.full(piece.shape, np.inf)
        base[valid] = self.id_len_np[ids] / u - np.log2(u)
        for r, ((_, lo, _), occ) in enumerate(zip(stretches, occs)):
            for a, b, v in occ:
                base[r, a - lo, b - a - 1] = -self._log2[upper[v]]
        # Re-index by end offset i = j + l (column l - 1), inf where j < 0.
        i_idx = np.arange(longest + 1)[:, None]
        j_idx = i_idx - ell[None, :]
        ok = j_idx >= 0
        cost = base[:, np.where(ok, j_idx, 0), np.broadcast_to(ell - 1, j_idx.shape)]
        cost[:, ~ok] = np.inf
        return cost, ns, width, longest

    def _np_pass(
        self,
        m0: float,
        counts: dict[str, int],
        upper: dict[str, int],
        lex: int,
        tables: tuple[np.ndarray, np.ndarray, int, int],
    ) -> tuple[float, int]:
        """One DP pass of :meth:`_dp_bound` on the tables of :meth:`_np_tables`."""
        cost, ns, width, longest = tables
        lm = math.log2(m0) + _LOG2E
        total = lex - m0 * _LOG2E
        for v, c in counts.items():
            if c:
                total += c * (lm - math.log2(upper[v]))
        t = cost.shape[0]
        # dp[:, width + i] is the best cost of offset i; the left pad stays inf.
        dp = np.full((t, width + longest + 1), np.inf)
        dp[:, width] = 0.0
        arg = np.zeros((t, longest + 1), dtype=np.int64)
        rows = np.arange(t)
        for i in range(1, longest + 1):
            cand = dp[:, i : width + i][:, ::-1] + cost[:, i]
            k = cand.argmin(axis=1)
            dp[:, width + i] = cand[rows, k] + lm
            arg[:, i] = k + 1
        ends = dp[rows, width + ns]
        value = float(total + ends.sum())
        if not math.isfinite(value):
            return math.inf, 0
        n_uses = 0
        arg_l = arg.tolist()
        for r in range(t):
            i = int(ns[r])
            row = arg_l[r]
            while i > 0:
                i -= row[i]
                n_uses += 1
        return value, n_uses

    def _dp_values(
        self,
        sub_v: frozenset[str],
        stretches: list[tuple[int, int, int]],
        occs: list[list[tuple[int, int, str]]],
        upper: dict[str, int],
    ) -> list[_StretchDP]:
        """Per stretch: length, V-occurrence edges and admissible new pieces with costs.

        Costs exclude the per-use constant ``log2(m0 e)``; computed once per node
        and reused for every ``m0``.
        """
        word_id = self.word_id
        banned = {word_id[w] for w in sub_v}
        id_len = self.id_len
        log2 = self._log2
        # Pass 1: admissible pieces per stretch (no V occurrence inside, not a
        # substring of a V word) and their occurrence counts over all stretches.
        u_new: Counter[int] = Counter()
        pieces_all: list[
            tuple[int, int, list[tuple[int, int, int]], list[tuple[int, int, str]]]
        ] = []
        for (sid, lo, hi), occ in zip(stretches, occs):
            n = hi - lo
            rows = self.sub_ids[sid]
            e_min = _first_occurrence_end(occ, lo, n)
            pieces: list[tuple[int, int, int]] = []
            for j in range(n):
                row = rows[lo + j]
                # piece [j, i) may not contain an occurrence: i < e_min[j], i <= n
                i_max = min(e_min[j] - 1, n)
                for i in range(j + 1, i_max + 1):
                    wid = row[i - j - 1]
                    if wid in banned:
                        continue
                    pieces.append((j, i, wid))
                    u_new[wid] += 1
            pieces_all.append((n, lo, pieces, occ))
        out = []
        for n, lo, pieces, occ in pieces_all:
            ends_v: dict[int, list[tuple[int, float]]] = {}
            for a, b, v in occ:
                ends_v.setdefault(b - lo, []).append((a - lo, -log2[upper[v]]))
            allowed_rows: list[list[tuple[int, float, int]]] = [[] for _ in range(n + 1)]
            for j, i, wid in pieces:
                u = u_new[wid]
                allowed_rows[i].append((j, id_len[wid] / u - log2[u], wid))
            out.append((n, ends_v, allowed_rows))
        return out


def _screened_search(
    sentences: list[str], node_limit: int | None, time_limit: float | None
) -> _Search:
    """The screened heuristic: segment-and-repair incumbent, then one guided dive."""
    search = _Search(sentences, True, node_limit, time_limit=time_limit)
    parses = search.segment_and_repair()
    search.offer([w for p in parses for w in p])
    letters = sum(len(s) for s in sentences)
    budget = min(max(_DIVE_WORK // letters, _DIVE_MIN), _DIVE_MAX)
    if node_limit is not None:
        budget = min(budget, node_limit)
    if budget < _DIVE_K * letters // _DIVE_WORD:
        # The budget cannot cover a dive of the expected depth (about one word
        # per _DIVE_WORD letters, _DIVE_K children each): keep the incumbent.
        search.exhausted = False
        return search
    regions = [(i, 0, len(s)) for i, s in enumerate(sentences)]
    root = search._expand([], frozenset(), {}, 0, 0.0, 0, regions, frozenset())
    end = search.nodes + budget
    if root is not None:
        search.dive(root, _DIVE_K, end)
        # The rest of the budget: the screened branch and bound (best bound first).
        if search.nodes < end and not search.stopped:
            search._pass_end = end
            search._search(root)
            search._pass_end = None
            search.exhausted = search.nodes <= end and not search.stopped
    else:
        search.exhausted = not search.stopped
    return search


def mdl_vocabulary(
    sentences: list[str],
    screening: bool = True,
    *,
    node_limit: int | None = None,
    time_limit: float | None = None,
) -> Vocabulary:
    """Minimum-description-length vocabulary of the sentences (Sec. 3.2).

    Minimises ``DL = sum_{w in V} |w| - sum_i c_i log2(c_i / M)`` over
    substring-free vocabularies ``V`` that parse every sentence (parses are then
    unique, see the module docstring).

    Args:
        sentences: the symbol sentences, non-empty strings.
        screening: apply the paper's candidate screening and the bounded
            heuristic search of the module docstring (fast, may miss the
            optimum, deterministic); ``False`` returns a global optimum.
        node_limit: optional cap on search nodes; when it is hit the best
            vocabulary found so far is returned (no longer guaranteed optimal;
            ``complete`` is then ``False``).
        time_limit: optional cap on the search time in seconds, same effect.

    Returns:
        :class:`Vocabulary` with the words, the parse of every sentence and the
        description length.

    Raises:
        ConfigError: ``sentences`` is not a non-empty list of str.
        ValueRangeError: a sentence is empty.

    Example:
        >>> voc = mdl_vocabulary(["abcabc", "abc", "xabc"], screening=False)
        >>> voc.words, voc.parses[2]
        (['abc', 'x'], ['x', 'abc'])
    """
    sents = _check_sentences(sentences)
    if node_limit is not None and node_limit < 1:
        raise ConfigError(f"node_limit must be >= 1 or None, got {node_limit}")
    if time_limit is not None and not time_limit > 0:
        raise ConfigError(f"time_limit must be > 0 or None, got {time_limit}")
    if screening:
        search = _screened_search(sents, node_limit, time_limit)
        complete = search.exhausted
    else:
        t_start = time.perf_counter()
        # Warm start (any valid vocabulary only tightens the bound, the result
        # stays exact): the screened heuristic, or the sentences themselves.
        warm = _screened_search(sents, node_limit, None if time_limit is None else 0.5 * time_limit)
        incumbent, nodes0 = warm.best_words, warm.nodes
        if _substring_free(sents) and description_length([[s] for s in sents]) < warm.best_cost:
            incumbent = list(dict.fromkeys(sents))
        remaining = None
        if time_limit is not None:
            remaining = max(time_limit - (time.perf_counter() - t_start), 1e-3)
        search = _Search(
            sents,
            False,
            node_limit,
            incumbent=incumbent,
            time_limit=remaining,
            split_uses=_SPLIT_USES,
        )
        search.run()
        search.nodes += nodes0
        complete = search.exhausted
    parses = []
    for s in sents:
        p = parse_sentence(s, search.best_words)
        assert p is not None, "internal error: best vocabulary does not parse"
        parses.append(p)
    words: list[str] = []
    seen: set[str] = set()
    for p in parses:
        for w in p:
            if w not in seen:
                seen.add(w)
                words.append(w)
    return Vocabulary(
        words=words,
        parses=parses,
        description_length=description_length(parses),
        nodes=search.nodes,
        complete=complete,
    )
