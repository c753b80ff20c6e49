"""Admissible lower bounds on the description length below a search node.

The search (:mod:`torchballet.learn.vocabulary.search`) keeps, per sentence, an
unparsed stretch; a node holds the vocabulary ``V`` so far, its use counts
``c`` (``M`` uses, ``S = sum c log2 c``) and the lexicon length.  Two bounds cut
its subtree when they reach the best complete vocabulary found so far.

Bound 1 (:func:`concave_code_bound`): the code length ``f(c) = M log2 M - S``
never decreases when a use is added
(``(M+1)log(M+1) - M log M >= (c+1)log(c+1) - c log c`` since ``M >= c``) and is
concave.  Each of the ``t`` remaining stretches starts with a use of a new word,
and covering the stretches takes at least ``D >= t`` more uses
(:func:`min_tokens`), so the final code length is at least the minimum of ``f``
over adding ``D`` uses, ``t`` of them on new words; by concavity it is at a
vertex: all ``D`` on one new word, or ``t`` on a new word and ``D - t`` on the
most used word of ``V``.

Bound 2, the DP bound (:func:`dp_tables`, :func:`dp_pass`): linearise the code
length per use (a chord of ``-c log c`` and a tangent of ``M log M``) and
minimise it over the parse of every stretch by dynamic programming.  It is
written once, vectorised over stretches with numpy; the screened search runs it
over the screened pieces only (a heuristic, not a bound on vocabularies with
once-occurring words), the exact search over all admissible pieces.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from torchballet.learn.vocabulary.description_length import xlog2x

__all__ = [
    "SubstringIndex",
    "DPTables",
    "concave_code_bound",
    "dp_pass",
    "dp_tables",
    "first_occurrence_end",
    "min_tokens",
]

LOG2E = math.log2(math.e)

# (sentence id, lo, hi): the unparsed stretch sentences[sid][lo:hi].
Stretch = tuple[int, int, int]
# V-word occurrences inside a stretch: (start, end, word), sorted.
Occurrences = list[tuple[int, int, str]]


@dataclass(frozen=True)
class SubstringIndex:
    """Integer ids of all distinct substrings of the sentences, and their tables.

    Attributes:
        occ: overlapping occurrences of every substring in all sentences (an
            upper bound on its uses in any parse).
        word_id: the id of each substring; ``id_word`` and ``id_len`` invert it.
        sub_ids: per sentence, ``sub_ids[sid][j][i - j - 1]`` is the id of ``s[j:i]``.
        sub_np: the same as arrays, ``sub_np[sid][p, l - 1]`` the id of
            ``s[p:p + l]`` (``-1`` past the end).
        id_len_np: the lexicon price of each substring (``id_len`` times the price
            of a letter), float64.
        log2: ``log2(u)`` for the occurrence counts ``u`` (``log2[0] = 0``).
    """

    occ: dict[str, int]
    word_id: dict[str, int]
    id_word: list[str]
    id_len: list[int]
    sub_ids: list[list[list[int]]]
    sub_np: list[np.ndarray]
    id_len_np: np.ndarray
    log2: list[float]

    @classmethod
    def build(cls, sentences: Sequence[str], letter_bits: float = 1.0) -> SubstringIndex:
        """Index every substring of ``sentences`` (non-empty strings).

        ``id_len_np`` holds each substring's lexicon price, ``letter_bits`` per letter.
        """
        occ: Counter[str] = Counter()
        for s in sentences:
            n = len(s)
            for i in range(n):
                for j in range(i + 1, n + 1):
                    occ[s[i:j]] += 1
        word_id = {w: k for k, w in enumerate(occ)}
        sub_ids = [
            [[word_id[s[j:i]] for i in range(j + 1, len(s) + 1)] for j in range(len(s))]
            for s in sentences
        ]
        width = max(len(s) for s in sentences)
        sub_np: list[np.ndarray] = []
        for rows in sub_ids:
            tab = np.full((len(rows), width), -1, dtype=np.int64)
            for p, row in enumerate(rows):
                tab[p, : len(row)] = row
            sub_np.append(tab)
        id_len = [len(w) for w in occ]
        n_max = max(len(s) for s in sentences) + 1
        return cls(
            occ=dict(occ),
            word_id=word_id,
            id_word=list(occ),
            id_len=id_len,
            sub_ids=sub_ids,
            sub_np=sub_np,
            id_len_np=letter_bits * np.asarray(id_len, dtype=np.float64),
            log2=[0.0] + [math.log2(u) for u in range(1, 2 * n_max * len(sentences) + 2)],
        )


class DPTables(NamedTuple):
    """Per-use edge costs of the DP bound for the stretches of one node.

    Attributes:
        cost: ``(t, longest + 1, width)``: ``cost[r, i, l - 1]`` is the cost (less
            ``log2(m0 e)``) of the edge of length ``l`` ending at offset ``i`` of
            stretch ``r`` (``inf`` where there is none).
        n: ``(t,)`` the stretch lengths.
        width: the longest edge.
        longest: the longest stretch.
        piece_id: ``(t, longest + 1, width)`` the substring id of each new-piece
            edge (``-1`` for ``V``-word edges and no edge), or ``None`` when not asked for.
    """

    cost: np.ndarray
    n: np.ndarray
    width: int
    longest: int
    piece_id: np.ndarray | None = None


def first_occurrence_end(occ: Sequence[tuple[int, int, Any]], lo: int, n: int) -> list[int]:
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


def min_tokens(occ: Occurrences, lo: int, hi: int) -> int:
    """Fewest tokens covering ``[lo, hi)`` when a token may not properly contain a V word.

    A relaxation of the parse (greedy is optimal for it), so a lower bound on
    the number of uses the stretch still needs.
    """
    n_tokens = 0
    pos = lo
    while pos < hi:
        reach = hi
        for a, b, _ in occ:
            if a == pos:
                reach = min(reach, b)
            elif a > pos:
                reach = min(reach, b - 1)
        pos = reach
        n_tokens += 1
    return n_tokens


def concave_code_bound(m: int, s: float, d: int, t: int, counts: dict[str, int]) -> float:
    """Bound 1: the least code length after ``d`` more uses, ``t`` of them on new words.

    Args:
        m: uses so far (``M``).
        s: ``sum c log2 c`` over the uses so far.
        d: the number of uses still needed (at least ``t``).
        t: the number of unparsed stretches (each starts with a new word).
        counts: uses of each word of ``V``.

    Returns:
        The minimum of ``f(c + delta)`` over the vertices of the concave problem.
    """
    tot = xlog2x(m + d)
    code_lb = tot - s - xlog2x(d)
    if counts:
        cmax = max(counts.values())
        code_lb = min(code_lb, tot - s + xlog2x(cmax) - xlog2x(cmax + d - t) - xlog2x(t))
    return code_lb


def dp_tables(
    index: SubstringIndex,
    banned: frozenset[str],
    stretches: list[Stretch],
    occs: list[Occurrences],
    upper: dict[str, int],
    caps: tuple[list[np.ndarray], int] | None = None,
    with_ids: bool = False,
) -> DPTables:
    """Edge costs of the DP bound, computed once per node and reused for every ``m0``.

    With ``U_w >= c_w`` (uses are occurrences) the chord of ``-c log c`` on
    ``[0, U_w]`` gives ``-c_w log c_w >= -c_w log U_w``, and the tangent of the
    convex ``M log M`` at any ``m0 > 0`` gives
    ``M log M >= M (log m0 + log e) - m0 log e``.  So the code length is at
    least ``sum_uses log2(m0 e / U_w) - m0 log2 e`` and a new word's length is
    at least ``sum_uses |w| / U_w``: a cost per use.  New pieces may not contain
    a ``V``-word occurrence nor be ``banned`` (substrings of ``V`` words,
    forbidden words).  A new word is used only inside the remaining stretches,
    so its ``U_w`` counts its admissible occurrences there (overlapping).

    Args:
        index: the substring index of the sentences.
        banned: words that may not be new pieces.
        stretches: the ``t`` unparsed stretches.
        occs: the ``V``-word occurrences inside each stretch.
        upper: an upper bound on the final uses of each ``V`` word.
        caps: for the screened search, per sentence the longest screened piece
            from each position and the longest of all; ``None``: every piece.
        with_ids: also return the piece id of every edge (for the word split).

    Returns:
        The tables of :func:`dp_pass`.
    """
    t = len(stretches)
    ns = np.asarray([hi - lo for _, lo, hi in stretches], dtype=np.int64)
    longest = int(ns.max())
    width = longest
    if caps is not None:
        occ_len = max((b - a for occ in occs for a, b, _ in occ), default=1)
        width = min(longest, max(caps[1], occ_len))
    piece = np.full((t, longest, width), -1, dtype=np.int64)
    e_min = np.full((t, longest), longest + 1, dtype=np.int64)
    cap = np.full((t, longest), width, dtype=np.int64)
    for r, ((sid, lo, hi), occ) in enumerate(zip(stretches, occs)):
        n = hi - lo
        piece[r, :n] = index.sub_np[sid][lo:hi, :width]
        if caps is not None:
            cap[r, :n] = caps[0][sid][lo:hi]
        if occ:
            e_min[r, :n] = first_occurrence_end(occ, lo, n)[:n]
    ell = np.arange(1, width + 1)
    end = np.arange(longest)[None, :, None] + ell[None, None, :]
    valid = (end <= ns[:, None, None]) & (end < e_min[:, :, None])
    valid &= ell[None, None, :] <= cap[:, :, None]
    ban = np.zeros(len(index.id_len), dtype=bool)
    word_id = index.word_id
    ban[[word_id[w] for w in banned if w in word_id]] = True
    safe = np.maximum(piece, 0)
    valid &= (piece >= 0) & ~ban[safe]
    ids = piece[valid]
    u_new = np.bincount(ids, minlength=len(index.id_len)).astype(np.float64)
    u = u_new[ids]
    base = np.full(piece.shape, np.inf)
    base[valid] = index.id_len_np[ids] / u - np.log2(u)
    for r, ((_, lo, _), occ) in enumerate(zip(stretches, occs)):
        for a, b, v in occ:
            base[r, a - lo, b - a - 1] = -index.log2[upper[v]]
    # Re-index by end offset i = j + l (column l - 1), inf where j < 0.
    i_idx = np.arange(longest + 1)[:, None]
    j_idx = i_idx - ell[None, :]
    ok = j_idx >= 0
    rows = np.where(ok, j_idx, 0)
    cols = np.broadcast_to(ell - 1, j_idx.shape)
    cost = base[:, rows, cols]
    cost[:, ~ok] = np.inf
    piece_id = None
    if with_ids:
        piece_id = np.where(valid, piece, -1)[:, rows, cols]
        piece_id[:, ~ok] = -1
    return DPTables(cost, ns, width, longest, piece_id)


def dp_pass(
    m0: float,
    counts: dict[str, int],
    upper: dict[str, int],
    lex: float,
    tables: DPTables,
    piece_uses: Counter[int] | None = None,
) -> tuple[float, int]:
    """Bound 2 at the tangent point ``m0``: the DP over the edges of :func:`dp_tables`.

    Args:
        m0: the tangent point of ``M log M`` (any ``m0 > 0`` gives a bound).
        counts: uses of each ``V`` word so far.
        upper: an upper bound on the final uses of each ``V`` word.
        lex: the lexicon price of ``V``.
        tables: the node's edge costs.
        piece_uses: if given (needs ``tables.piece_id``), filled with the number
            of uses of each new piece (by substring id) in the DP's parse.

    Returns:
        ``(bound, uses)``: the lower bound (``inf`` when a stretch has no relaxed
        parse) and the number of uses in the DP's parse.
    """
    cost, ns, width, longest, piece_id = tables
    lm = math.log2(m0) + LOG2E
    total = lex - m0 * LOG2E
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
    if piece_uses is not None:
        piece_uses.clear()
    ends = dp[rows, width + ns]
    value = float(total + ends.sum())
    if not math.isfinite(value):
        return math.inf, 0
    n_uses = 0
    arg_l = arg.tolist()
    pid = None if piece_uses is None or piece_id is None else piece_id.tolist()
    for r in range(t):
        i = int(ns[r])
        row = arg_l[r]
        while i > 0:
            if pid is not None and piece_uses is not None:
                wid = pid[r][i][row[i] - 1]
                if wid >= 0:
                    piece_uses[wid] += 1
            i -= row[i]
            n_uses += 1
    return value, n_uses
