"""The paper's candidate screening and the segment-and-repair heuristic.

``screening=True`` applies the paper's candidate screening: a new word must occur
at least twice in the sentences (occurrences may overlap), unless it is *needed*:
it covers a symbol occurrence that no repeated substring of two or more symbols
covers.  Where nothing screened fits at a stretch end, the once-occurring words
there are allowed too, so a result always exists.  The screened mode is a
heuristic with a bounded amount of work, not a safe pruning and not an
exhaustive search (on random tiny instances the screened tree alone missed the
optimum in 15 % of the cases):

1. **Segment and repair** (:func:`segment_and_repair`; always completes,
   ``O(letters x longest repeat)`` per round): every sentence is segmented by a
   Viterbi DP into repeated substrings and letters at the per-use cost
   ``|w| / c + log2(M / c)`` (``c``: occurrences, then the uses of the previous
   round; 8 rounds), and :func:`repair` splits words at the longest other word
   they contain until the set is substring-free.  A split keeps every parse
   valid, so the result is always a valid vocabulary of screened words; it is
   the incumbent.  It tends to end near the one-letter vocabulary plus a few
   frequent bigrams (one short word inside many long ones splits them all).
2. **Guided dive** of the branch and bound: at every node the best-bound child
   among the first ``DIVE_K`` options in value order, backtracking only when all
   of them fail, then best-bound branch and bound on what is left of a node
   budget of ``DIVE_WORK / letters`` (between ``DIVE_MIN`` and ``DIVE_MAX``,
   :func:`dive_budget`).  The DP bound of the screened search runs over the
   screened pieces only (substrings occurring at least twice, and letters; all
   pieces where those cannot cover a stretch).  Where that budget is below the
   expected dive depth (``DIVE_K`` nodes per ``DIVE_WORD`` letters) the dive is
   skipped: at about 1,000 letters (the paper's 20 sentences) dives dead-end and
   thrash, so the result there is the segment-and-repair vocabulary.
   ``complete`` is ``True`` only when the screened tree was exhausted within the
   budget; its pruning uses the screened-pieces bound, which is not a lower
   bound on vocabularies with once-occurring words, so even then the result can
   miss the best screened vocabulary (CMU 05: 825.3 here, 816.1 with the bound
   over all pieces).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from torchballet.learn.vocabulary.bounds import SubstringIndex
from torchballet.learn.vocabulary.description_length import EPS, description_length

__all__ = ["Screening", "dive_budget", "repair", "screen", "segment_and_repair"]

DIVE_K = 3  # screened dive: best-bound child among the next 3 options
DIVE_WORK = 80_000  # screened dive: node budget times letters
DIVE_MIN, DIVE_MAX = 50, 600  # screened dive: node budget range
DIVE_WORD = 10  # screened dive: expected letters per word (depth estimate)


class Screening(NamedTuple):
    """The screened candidates of a set of sentences.

    Attributes:
        cap: per sentence and position, the longest piece from there that the
            screened DP uses (the longest repeated substring starting there, at
            least one letter).
        cap_np: ``cap`` as int64 arrays.
        cap_max: the largest entry of ``cap``.
        allowed: the words that pass screening (occur twice, or are needed).
    """

    cap: list[list[int]]
    cap_np: list[np.ndarray]
    cap_max: int
    allowed: set[str]


def screen(sentences: Sequence[str], occ: dict[str, int]) -> Screening:
    """Apply the paper's candidate screening.

    Args:
        sentences: the sentences.
        occ: overlapping occurrences of every substring (see :class:`SubstringIndex`).

    Returns:
        The screened pieces.
    """
    cap = []
    for s in sentences:
        n = len(s)
        row = []
        for p in range(n):
            ln = 1
            while p + ln < n and occ[s[p : p + ln + 1]] >= 2:
                ln += 1
            row.append(ln)
        cap.append(row)
    # A symbol occurrence is "needed" when no repeated substring of two or more
    # symbols covers it; once-occurring words covering it are kept.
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
    cap_np = [np.asarray(r, dtype=np.int64) for r in cap]
    return Screening(cap, cap_np, max(max(r) for r in cap), allowed)


def dive_budget(letters: int, node_limit: int | None) -> int | None:
    """Node budget of the guided dive, ``None`` where the dive is skipped.

    The budget cannot cover a dive of the expected depth (about one word per
    ``DIVE_WORD`` letters, ``DIVE_K`` children each) on long inputs: then the
    segment-and-repair incumbent is kept.
    """
    budget = min(max(DIVE_WORK // letters, DIVE_MIN), DIVE_MAX)
    if node_limit is not None:
        budget = min(budget, node_limit)
    if budget < DIVE_K * letters // DIVE_WORD:
        return None
    return budget


def repair(parses: list[list[str]]) -> list[list[str]]:
    """Split words until no word is a substring of another (parses stay valid).

    Args:
        parses: one list of words per sentence.

    Returns:
        The parses with every word that contains another word split at the
        longest word it contains.
    """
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


def segment_and_repair(
    sentences: Sequence[str],
    index: SubstringIndex,
    cap: list[list[int]] | None,
    rounds: int = 8,
    letter_bits: float = 1.0,
) -> list[list[str]]:
    """A valid vocabulary without search: Viterbi segmentation, then word splits.

    Each sentence is segmented by dynamic programming into candidate pieces
    (with ``cap``: substrings occurring at least twice, and letters) at a
    per-use cost ``b |w| / c + log2(M / c)`` (``b`` the price of a letter); ``c``
    is the number of occurrences in the first round and the number of uses of the
    previous round later. :func:`repair` then splits words until the set is
    substring-free, which keeps every parse valid.

    Args:
        sentences: the sentences.
        index: their substring index.
        cap: the screening caps of :func:`screen`, or ``None`` for every piece.
        rounds: the number of re-segmentation rounds.
        letter_bits: price of a lexicon letter.

    Returns:
        The parses of the best round (the one-letter parses if none is better).
    """
    occ = index.occ
    id_word = index.id_word
    counts: Counter[str] | None = None
    best: list[list[str]] = [list(s) for s in sentences]
    best_dl = description_length(best, letter_bits)
    m0 = max(sum(len(s) for s in sentences) / 3.0, 1.0)
    for _ in range(rounds):
        m = m0 if counts is None else float(sum(counts.values()))
        raw: list[list[str]] = []
        for sid, s in enumerate(sentences):
            n = len(s)
            rows = index.sub_ids[sid]
            dp = [0.0] + [math.inf] * n
            back = [0] * (n + 1)
            for j in range(n):
                base = dp[j]
                row = rows[j]
                top = n - j if cap is None else cap[sid][j]
                for ln in range(1, top + 1):
                    w = id_word[row[ln - 1]]
                    c = occ[w] if counts is None else counts.get(w, 0)
                    lexicon = letter_bits * ln
                    cost = lexicon / c + math.log2(m / c) if c else lexicon + math.log2(m)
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
        parses = repair(raw)
        dl = description_length(parses, letter_bits)
        if dl < best_dl - EPS:
            best, best_dl = parses, dl
    return best
