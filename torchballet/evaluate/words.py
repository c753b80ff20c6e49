"""Why are the MDL words short? Symbol strings of repeated true moves.

For synthetic ballet (ground truth per arm) the sentences are made as
:func:`torchballet.learn.fit` makes them (:func:`~torchballet.learn.quantize.symbolize`
with the fit defaults, FCM seeded with 0, both arms of every clip), and then for
every true move instance ``[s, e)`` its symbol string: the letters of the frame
labels over ``[s, e)``, repeats collapsed.  Per seed and per move type it reports

* ``instances``, ``distinct`` strings, ``modal_share`` (share of instances with the
  most common string), ``median_letters``;
* the same for the *interior* string (the letters left after stripping, at each
  end, the letters that the neighbouring holds also use), which separates
  variation at the move's ends from variation inside it;
* ``chatter``: share of instances whose string revisits a letter (``"abca"``).

Per hold type: how many symbols the holds of that pose get (``hold_symbols``,
the modal letter of each hold instance) and the share of hold instances whose
frames carry more than one letter (``hold_split``).  Overall: symbols used, the
screened MDL vocabulary of the sentences (word count, mean word length per word
and per use, ``DL`` and its ratio to the one-letter vocabulary's ``DL``) and how
well words align with moves (``words_per_move``: distinct words over the middle
80 % of the move's frames; ``move_is_one_word``: share of moves covered by one word).

``oracle``: the sentences parsed by the truth (one word per true segment, a held
pose one letter): its ``DL`` ratio, the share of its words that are a substring of
no other word (the MDL search only accepts substring-free vocabularies), the ``DL``
after the search's own repair makes it substring-free, and (``bits_*``) the ratios
with every lexicon letter priced ``log2(symbols)`` bits, the code's unit, for the
truth parse and for whole sentences as words.  ``--exact-s`` also runs the
unscreened search for that many seconds.

``scripts/study_words.py`` prints :func:`study_seed` per seed and
:func:`summarise_words` as JSON.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import Counter, defaultdict
from typing import Any

import torch

from torchballet.data.synthetic import synthetic_ballet
from torchballet.learn.quantize import SYMBOLS, Symbolization, symbolize
from torchballet.learn.vocabulary import description_length, mdl_vocabulary
from torchballet.learn.vocabulary.screening import repair

__all__ = ["study_seed", "summarise_words"]


def _collapse(labels: list[int]) -> str:
    out: list[str] = []
    for x in labels:
        c = SYMBOLS[x]
        if not out or out[-1] != c:
            out.append(c)
    return "".join(out)


def _modal(items: list[str]) -> tuple[int, float]:
    """(distinct, share of the most common)."""
    count = Counter(items)
    return len(count), count.most_common(1)[0][1] / len(items)


def _word_spans(runs: list[tuple[int, int, int]], parse: list[str]) -> list[tuple[int, int, int]]:
    """Per word of the parse ``(start_frame, end_frame, word_index_in_parse)``."""
    spans = []
    pos = 0
    for w_i, w in enumerate(parse):
        spans.append((runs[pos][0], runs[pos + len(w) - 1][1], w_i))
        pos += len(w)
    return spans


def _oracle_parses(
    runs: list[list[tuple[int, int, int]]], truth: list[list[tuple[int, int, str]]]
) -> list[list[str]]:
    """Parse every sentence by the truth: one word per true segment.

    Each run (letter) goes to the true segment it overlaps most, except that a run
    covering at least half of a hold goes to that hold (a held pose is one letter,
    the most favourable reading); the word of a segment is the string of its
    letters (segments that get no letter get no word).
    """
    parses = []
    for rs, segs in zip(runs, truth):
        owner = []
        for a, b, _ in rs:
            best, best_ov, hold = 0, -1, None
            for j, (s, e, name) in enumerate(segs):
                ov = min(b, e) - max(a, s)
                if ov <= 0:
                    continue
                if ov > best_ov:
                    best, best_ov = j, ov
                if name.startswith("hold") and 2 * ov >= e - s and hold is None:
                    hold = j
            owner.append(best if hold is None else hold)
        # owners must be non-decreasing for the words to spell the sentence
        for r in range(1, len(owner)):
            owner[r] = max(owner[r], owner[r - 1])
        words: list[str] = []
        for r, (_, _, k) in enumerate(rs):
            if r > 0 and owner[r] == owner[r - 1]:
                words[-1] += SYMBOLS[k]
            else:
                words.append(SYMBOLS[k])
        parses.append(words)
    return parses


def _dl_bits(parses: list[list[str]], n_letters: int) -> float:
    """``DL`` with the lexicon priced in bits: ``log2(n_letters)`` per letter of a word."""
    per = math.log2(n_letters)
    lexicon = per * sum(len(w) for w in {w for p in parses for w in p})
    return (
        lexicon + description_length(parses) - sum(len(w) for w in {w for p in parses for w in p})
    )


def _substring_free(words: set[str]) -> float:
    """Share of the words that are a substring of no other word."""
    ws = sorted(words)
    bad = {w for w in ws for v in ws if w != v and w in v}
    return 1.0 - len(bad) / len(ws)


def study_seed(
    seed: int,
    n_sequences: int,
    sym_options: dict[str, Any],
    mdl: bool,
    exact_s: float | None = None,
) -> dict:
    """The symbol strings of one synthetic ballet training set (see the module docstring).

    Args:
        seed: seed of ``synthetic_ballet``.
        n_sequences: clips in the set.
        sym_options: extra :func:`~torchballet.learn.quantize.symbolize` keyword arguments.
        mdl: also run the MDL vocabulary search and align its words with the moves.
        exact_s: also run the unscreened search with this time limit, seconds.

    Returns:
        a plain dict of the figures.
    """
    clips = synthetic_ballet(n_sequences, fps=25.0, seed=seed)
    seqs, truth = [], []
    for c in clips:
        for a in range(2):
            seqs.append(c.angles[:, a])
            truth.append(c.segments[a])
    opts = {"n_clusters": 30, "n_symbols": 21, "min_dwell": 3}
    opts.update(sym_options)
    t0 = time.perf_counter()
    sym: Symbolization = symbolize(seqs, generator=torch.Generator().manual_seed(0), **opts)
    t_sym = time.perf_counter() - t0
    moves: dict[str, list[str]] = defaultdict(list)
    interiors: dict[str, list[str]] = defaultdict(list)
    chatter: dict[str, list[bool]] = defaultdict(list)
    hold_letter: dict[str, list[str]] = defaultdict(list)
    hold_split: dict[str, list[bool]] = defaultdict(list)
    move_instances: list[tuple[int, int, int]] = []  # (sequence, start, end)
    for i, (lab_t, segs) in enumerate(zip(sym.labels, truth)):
        lab = lab_t.tolist()
        for j, (s, e, name) in enumerate(segs):
            letters = _collapse(lab[s:e])
            if name.startswith("hold"):
                pose = name.removeprefix("hold:")
                hold_letter[pose].append(Counter(lab[s:e]).most_common(1)[0][0])
                hold_split[pose].append(len(letters) > 1)
                continue
            moves[name].append(letters)
            chatter[name].append(len(set(letters)) < len(letters))
            # strip the letters the neighbouring holds use
            before = set(_collapse(lab[segs[j - 1][0] : segs[j - 1][1]])) if j > 0 else set()
            after = (
                set(_collapse(lab[segs[j + 1][0] : segs[j + 1][1]])) if j + 1 < len(segs) else set()
            )
            lo, hi = 0, len(letters)
            while lo < hi and letters[lo] in before:
                lo += 1
            while hi > lo and letters[hi - 1] in after:
                hi -= 1
            interiors[name].append(letters[lo:hi])
            move_instances.append((i, s, e))
    per_move: dict[str, dict[str, Any]] = {}
    for name in sorted(moves):
        strings = moves[name]
        d, share = _modal(strings)
        di, share_i = _modal(interiors[name])
        per_move[name] = {
            "instances": len(strings),
            "distinct": d,
            "modal_share": round(share, 3),
            "modal": Counter(strings).most_common(1)[0][0],
            "median_letters": statistics.median(len(x) for x in strings),
            "interior_distinct": di,
            "interior_modal_share": round(share_i, 3),
            "interior_modal": Counter(interiors[name]).most_common(1)[0][0],
            "chatter": round(sum(chatter[name]) / len(strings), 3),
        }
    per_hold = {
        pose: {
            "instances": len(v),
            "hold_symbols": len(set(v)),
            "modal_symbol_share": round(Counter(v).most_common(1)[0][1] / len(v), 3),
            "hold_split": round(sum(hold_split[pose]) / len(v), 3),
        }
        for pose, v in sorted(hold_letter.items())
    }
    n_inst = sum(len(v) for v in moves.values())
    oracle = _oracle_parses(sym.runs, truth)
    one_letter = [list(s) for s in sym.sentences]
    one = description_length(one_letter)
    n_sym = len({c for s in sym.sentences for c in s})
    oracle_words = {w for p in oracle for w in p}
    # made substring-free by the MDL search's own repair (a valid vocabulary)
    repaired = repair(oracle)
    repaired_words = {w for p in repaired for w in p}
    out: dict[str, Any] = {
        "seed": seed,
        "letters": sum(len(s) for s in sym.sentences),
        "symbols_used": len({c for s in sym.sentences for c in s}),
        "symbolize_s": round(t_sym, 2),
        "moves": {
            "instances": n_inst,
            "types": len(moves),
            # instance-weighted over move types
            "modal_share": round(
                sum(per_move[n]["modal_share"] * len(moves[n]) for n in moves) / n_inst, 3
            ),
            "interior_modal_share": round(
                sum(per_move[n]["interior_modal_share"] * len(moves[n]) for n in moves) / n_inst,
                3,
            ),
            "distinct_per_type": round(statistics.mean(per_move[n]["distinct"] for n in moves), 2),
            "interior_distinct_per_type": round(
                statistics.mean(per_move[n]["interior_distinct"] for n in moves), 2
            ),
            "chatter": round(sum(sum(v) for v in chatter.values()) / n_inst, 3),
            "median_letters": statistics.median(len(x) for v in moves.values() for x in v),
        },
        "holds": {
            "symbols_per_pose": round(
                statistics.mean(h["hold_symbols"] for h in per_hold.values()), 2
            ),
            "hold_split": round(
                sum(sum(v) for v in hold_split.values()) / sum(len(v) for v in hold_split.values()),
                3,
            ),
        },
        # the truth as a parse: is it short in DL terms, is it a valid vocabulary?
        "oracle": {
            "words": len(oracle_words),
            "dl_ratio": round(description_length(oracle) / one, 3),
            "substring_free_share": round(_substring_free(oracle_words), 3),
            "repaired_words": len(repaired_words),
            "repaired_dl_ratio": round(description_length(repaired) / one, 3),
            # the same parses with every lexicon letter priced log2(symbols) bits,
            # the code's unit (the one-letter vocabulary and whole sentences for scale)
            "bits_dl_ratio": round(_dl_bits(oracle, n_sym) / _dl_bits(one_letter, n_sym), 3),
            "bits_sentences_dl_ratio": round(
                _dl_bits([[x] for x in sym.sentences], n_sym) / _dl_bits(one_letter, n_sym), 3
            ),
            "repaired_mean_use_letters": round(
                statistics.mean(len(w) for p in repaired for w in p), 2
            ),
        },
        "per_move": per_move,
        "per_hold": per_hold,
    }
    if mdl:
        t0 = time.perf_counter()
        voc = mdl_vocabulary(sym.sentences)
        t_mdl = time.perf_counter() - t0
        uses = [w for p in voc.parses for w in p]
        # words per move: the words whose frames overlap the move's middle 80 %
        n_words, one_word = [], 0
        spans = [_word_spans(r, p) for r, p in zip(sym.runs, voc.parses)]
        for i, s, e in move_instances:
            pad = (e - s) // 10
            lo, hi = s + pad, e - pad
            ws = {w for a, b, w in spans[i] if a < hi and b > lo}
            n_words.append(len(ws))
            one_word += len(ws) == 1
        out["mdl"] = {
            "words": len(voc.words),
            "mean_word_letters": round(statistics.mean(len(w) for w in voc.words), 2),
            "mean_use_letters": round(statistics.mean(len(w) for w in uses), 2),
            "max_word_letters": max(len(w) for w in voc.words),
            "dl": round(voc.description_length, 1),
            "dl_one_letter": round(one, 1),
            "dl_ratio": round(voc.description_length / one, 3),
            "bits_dl_ratio": round(_dl_bits(voc.parses, n_sym) / _dl_bits(one_letter, n_sym), 3),
            "words_per_move": round(statistics.mean(n_words), 2),
            "move_is_one_word": round(one_word / len(move_instances), 3),
            "mdl_s": round(t_mdl, 2),
        }
        if exact_s is not None:
            t0 = time.perf_counter()
            ex = mdl_vocabulary(sym.sentences, screening=False, time_limit=exact_s)
            ex_uses = [w for p in ex.parses for w in p]
            out["mdl_exact"] = {
                "words": len(ex.words),
                "mean_use_letters": round(statistics.mean(len(w) for w in ex_uses), 2),
                "dl_ratio": round(ex.description_length / one, 3),
                "complete": ex.complete,
                "s": round(time.perf_counter() - t0, 1),
            }
    return out


def summarise_words(results: list[dict[str, Any]], mdl: bool) -> dict[str, Any]:
    """Means over seeds of the headline figures of :func:`study_seed` results."""
    summary: dict[str, Any] = {}
    for key in ("modal_share", "interior_modal_share", "distinct_per_type", "chatter"):
        summary[f"moves_{key}"] = round(statistics.mean(r["moves"][key] for r in results), 3)
    summary["hold_symbols_per_pose"] = round(
        statistics.mean(r["holds"]["symbols_per_pose"] for r in results), 2
    )
    for key in (
        "dl_ratio",
        "substring_free_share",
        "words",
        "repaired_dl_ratio",
        "bits_dl_ratio",
        "bits_sentences_dl_ratio",
    ):
        summary[f"oracle_{key}"] = round(statistics.mean(r["oracle"][key] for r in results), 3)
    summary["hold_split"] = round(statistics.mean(r["holds"]["hold_split"] for r in results), 3)
    if mdl:
        for key in (
            "dl_ratio",
            "bits_dl_ratio",
            "mean_use_letters",
            "words_per_move",
            "move_is_one_word",
        ):
            summary[f"mdl_{key}"] = round(statistics.mean(r["mdl"][key] for r in results), 3)
    return summary
