"""The MDL vocabulary: the exact minimum-description-length set of words.

Second step of learning (Zhao, Wang & Shum, Sec. 3.2): the symbol sentences are
parsed into *words*, the candidate motion primitives.  :func:`mdl_vocabulary`
minimises the description length
(:mod:`~torchballet.learn.vocabulary.description_length`) over substring-free
vocabularies that parse every sentence.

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

A branch is cut when a lower bound (:mod:`~torchballet.learn.vocabulary.bounds`)
reaches the best complete vocabulary found so far (the one-letter vocabulary,
always valid, is the first): the lexicon grows by at least the number of
distinct letters of the remaining stretches that occur in no word of ``V``
(each needs a new word containing it), and by at least the shortest option at
any stretch end; the code length is bounded by concavity and by the DP bound
(a new word's occurrence count there is counted inside the remaining stretches
only: it cannot be used in the parsed part).  Children are expanded first and
visited in order of their lower bound.

Word splits: the relaxation's weak spot is compound pieces (two or more true
words glued together, cheap because the DP ignores that their parts could then
not be words).  So the exact search also branches on the new piece that the
DP's parse uses most (at least ``SPLIT_USES`` times): one child adds it to
``V``, the other forbids it for good (``forbidden``: no option, no DP piece).
These two children partition the vocabularies below the node, as the
stretch-end children do, so the search stays exact; in the first child every
compound containing the word is banned and the bound rises.  A forbidden set
only removes options, so forced-word propagation and all bounds stay valid.

With ``screening=False`` the screened heuristic
(:mod:`~torchballet.learn.vocabulary.screening`) and the whole-sentence
vocabulary (valid when no sentence contains another) only supply the first
incumbent, which keeps the result exact; at the paper's scale the sentences
themselves are a far better incumbent than any short search finds (the lexicon
costs one unit per letter, the code about log2(M / c) bits per use).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from torchballet.errors import ConfigError
from torchballet.learn.vocabulary import screening as _screening
from torchballet.learn.vocabulary.bounds import (
    DPTables,
    Occurrences,
    Stretch,
    SubstringIndex,
    concave_code_bound,
    dp_pass,
    dp_tables,
    min_tokens,
)
from torchballet.learn.vocabulary.description_length import (
    EPS,
    check_sentences,
    description_length,
    parse_sentence,
    substring_free,
    xlog2x,
)

__all__ = ["Vocabulary", "mdl_vocabulary"]

DIVE_NODES = 500  # node budget of each limited-discrepancy dive of the exact search
SPLIT_USES = 3  # exact search: split on a DP piece used at least this often


@dataclass(frozen=True)
class Vocabulary:
    """Result of :func:`mdl_vocabulary`.

    Attributes:
        words: the distinct words, in order of first use in the parses.
        parses: one list of words per sentence, concatenating exactly to it.
        description_length: ``b sum |w| - sum_i c_i log2(c_i / M)`` (``b`` the price of a
            lexicon letter, 1 by default).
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


def _forced_word(s: str, lo: int, hi: int, V: list[str], at_end: bool) -> str | None:
    """The first word of ``V`` that the stretch ``s[lo:hi]`` starts (``at_end``: ends) with."""
    match = s.endswith if at_end else s.startswith
    return next((v for v in V if match(v, lo, hi)), None)


class _Node(NamedTuple):
    """A search node after propagation: what is parsed, and where to branch."""

    V: list[str]
    sub_v: frozenset[str]
    counts: dict[str, int]
    M: int
    S: float
    lex: float
    stretches: list[Stretch]
    options: list[str]
    lower_bound: float
    forbidden: frozenset[str]
    split_word: str | None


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
        letter_bits: float = 1.0,
    ) -> None:
        self.sentences = sentences
        self.letter_bits = letter_bits
        self.split_uses = split_uses
        self.node_limit = node_limit
        self.deadline = None if time_limit is None else time.perf_counter() + time_limit
        self.stopped = False
        self.nodes = 0
        self.leaves = 0
        self._pass_end: int | None = None
        self.exhausted = False
        self.index = SubstringIndex.build(sentences, letter_bits)
        self.screened = _screening.screen(sentences, self.index.occ) if screening else None
        self.allowed = None if self.screened is None else self.screened.allowed
        # Incumbent: the one-letter vocabulary is always valid.
        text_counts: Counter[str] = Counter()
        for s in sentences:
            text_counts.update(s)
        self.best_words: list[str] = sorted(text_counts)
        self.best_cost = description_length([list(s) for s in sentences], letter_bits)
        self.best_m = sum(len(s) for s in sentences)
        if incumbent is not None:
            parses = [parse_sentence(s, incumbent) for s in sentences]
            if all(p is not None for p in parses) and substring_free(incumbent):
                ok = [p for p in parses if p is not None]
                cost = description_length(ok, letter_bits)
                if cost < self.best_cost:
                    self.best_cost, self.best_words = cost, list(incumbent)
                    self.best_m = sum(len(p) for p in ok)

    def offer(self, words: Sequence[str]) -> None:
        """Make ``words`` the incumbent if it is a valid vocabulary and better."""
        words = list(dict.fromkeys(words))
        parses = [parse_sentence(s, words) for s in self.sentences]
        if any(p is None for p in parses) or not substring_free(words):
            return
        ok = [p for p in parses if p is not None]
        cost = description_length(ok, self.letter_bits)
        if cost < self.best_cost - EPS:
            self.best_cost, self.best_words = cost, words
            self.best_m = sum(len(p) for p in ok)

    def root(self) -> _Node | None:
        """The root node: nothing parsed yet (``None`` if it is already cut)."""
        regions = [(i, 0, len(s)) for i, s in enumerate(self.sentences)]
        return self._expand([], frozenset(), {}, 0, 0.0, 0.0, regions, frozenset())

    def run(self) -> None:
        """The complete branch and bound (exact unless a node or time limit stops it)."""
        root = self.root()
        if root is not None:
            # Limited-discrepancy dives first (at most one detour from the best-
            # bound child), for a good incumbent early; then the complete search.
            for k in (0, 1) if self.split_uses is None else ():
                self._pass_end = self.nodes + DIVE_NODES
                self._search(root, k)
            self._pass_end = None
            self._search(root)
        self.exhausted = not self.stopped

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
            node.lex + self.letter_bits * len(w),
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
            if child.lower_bound >= self.best_cost - EPS:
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
        lex: float,
        regions: list[Stretch],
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
        stretches: list[Stretch] = []
        counts = dict(counts)
        for sid, lo, hi in regions:
            s = sents[sid]
            changed = True
            while changed and lo < hi:
                changed = False
                for at_end in (False, True):  # the front first, then the back
                    if lo >= hi:
                        break
                    v = _forced_word(s, lo, hi, V, at_end)
                    if v is None:
                        continue
                    c = counts[v]
                    S += xlog2x(c + 1) - xlog2x(c)
                    counts[v] = c + 1
                    M += 1
                    if at_end:
                        hi -= len(v)
                    else:
                        lo += len(v)
                    changed = True
            if lo < hi:
                stretches.append((sid, lo, hi))
        if not stretches:
            self.leaves += 1
            cost = lex + xlog2x(M) - S
            if cost < self.best_cost - EPS:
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
        occs: list[Occurrences] = []
        for sid, lo, hi in stretches:
            s = sents[sid]
            r_letters.update(s[lo:hi])
            occ: Occurrences = []  # V-word occurrences inside the stretch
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
            n_tokens_lb += min_tokens(occ, lo, hi)
        lex_lb = self.letter_bits * max(min_len_lb, len(r_letters - set("".join(V))))
        # Bound 1 (concavity of the code length).
        code_lb = concave_code_bound(M, S, max(n_tokens_lb, t), t, counts)
        bound = self.best_cost - EPS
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
        banned = sub_v | forbidden
        piece_uses: Counter[int] = Counter()
        screened = self.screened
        tables: DPTables
        if screened is not None:
            # Screened (heuristic) search: the DP over screened pieces only.
            caps = (screened.cap_np, screened.cap_max)
            tables = dp_tables(self.index, banned, stretches, occs, upper, caps)
        else:
            tables = dp_tables(self.index, banned, stretches, occs, upper, with_ids=True)
        for k in range(3):
            if screened is not None:
                value, n_uses = dp_pass(m0, counts, upper, lex, tables)
                if k == 0 and value == math.inf:
                    # The screened pieces cannot cover a stretch: use all pieces.
                    tables = dp_tables(self.index, banned, stretches, occs, upper)
                    value, n_uses = dp_pass(m0, counts, upper, lex, tables)
            else:
                value, n_uses = dp_pass(m0, counts, upper, lex, tables, piece_uses)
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
            id_len = self.index.id_len
            wid, n_used = max(piece_uses.items(), key=lambda kv: (kv[1], id_len[kv[0]]))
            if self.split_uses is not None and n_used >= self.split_uses:
                split_word = self.index.id_word[wid]
        return _Node(V, sub_v, counts, M, S, lex, stretches, opts, lower, forbidden, split_word)


def _screened_search(
    sentences: list[str],
    node_limit: int | None,
    time_limit: float | None,
    letter_bits: float = 1.0,
) -> _Search:
    """The screened heuristic: segment-and-repair incumbent, then one guided dive."""
    search = _Search(sentences, True, node_limit, time_limit=time_limit, letter_bits=letter_bits)
    assert search.screened is not None
    parses = _screening.segment_and_repair(
        sentences, search.index, search.screened.cap, letter_bits=letter_bits
    )
    search.offer([w for p in parses for w in p])
    budget = _screening.dive_budget(sum(len(s) for s in sentences), node_limit)
    if budget is None:
        search.exhausted = False
        return search
    root = search.root()
    end = search.nodes + budget
    if root is not None:
        search.dive(root, _screening.DIVE_K, end)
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
    letter_bits: float = 1.0,
) -> Vocabulary:
    """Minimum-description-length vocabulary of the sentences (Sec. 3.2).

    Minimises ``DL = b sum_{w in V} |w| - sum_i c_i log2(c_i / M)`` over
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
        letter_bits: ``b``, the price of one lexicon letter: 1 (the paper's
            count) or ``log2`` of the alphabet size
            (:func:`~torchballet.learn.vocabulary.description_length.letter_bits_of`),
            the lexicon in bits like the code.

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
    sents = check_sentences(sentences)
    if node_limit is not None and node_limit < 1:
        raise ConfigError(f"node_limit must be >= 1 or None, got {node_limit}")
    if time_limit is not None and not time_limit > 0:
        raise ConfigError(f"time_limit must be > 0 or None, got {time_limit}")
    if not (
        isinstance(letter_bits, (int, float)) and math.isfinite(letter_bits) and letter_bits > 0
    ):
        raise ConfigError(f"letter_bits must be a positive number, got {letter_bits!r}")
    if screening:
        search = _screened_search(sents, node_limit, time_limit, letter_bits)
        complete = search.exhausted
    else:
        t_start = time.perf_counter()
        # Warm start (any valid vocabulary only tightens the bound, the result
        # stays exact): the screened heuristic, or the sentences themselves.
        warm = _screened_search(
            sents, node_limit, None if time_limit is None else 0.5 * time_limit, letter_bits
        )
        incumbent, nodes0 = warm.best_words, warm.nodes
        whole = description_length([[s] for s in sents], letter_bits)
        if substring_free(sents) and whole < warm.best_cost:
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
            split_uses=SPLIT_USES,
            letter_bits=letter_bits,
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
        description_length=description_length(parses, letter_bits),
        nodes=search.nodes,
        complete=complete,
    )
