"""Time the MDL vocabulary search against sentence count, alphabet size and screening.

Sentences come from a seeded random word grammar (words of 2-5 letters without
repeated neighbours, a random Markov chain over words, sentences of 10-40 letters),
like the paper's symbol sentences.  Each row also gives the one-letter
vocabulary's description length (always valid: the ceiling the screened search
must not exceed).  In the same run a plain exhaustive baseline
(every segmentation of every sentence, keeping only substring-free ones, no
bounds) is timed on the same inputs under a time cap.

"Real" rows use the symbol sentences that ``symbolize`` (FCM seeded 0, one torch
thread) makes from both arms of ``synthetic_ballet(n, fps=25, seed)`` and from the
CMU subject 05 trials resampled to 25 fps (skipped with a reason when
``../shared/data/cmu`` is absent).  Each gives the default screened search
(``mdl_vocabulary(s)``, no limits: the call ``fit`` makes), the one-letter and
whole-sentence description lengths and, with ``--reference S``, the exact search
(``screening=False``) run for ``S`` seconds in the same invocation.

Prints one JSON document to stdout.

    python benchmarks/bench_vocabulary.py                  # full grid
    python benchmarks/bench_vocabulary.py --quick          # short run (< 1 min)
    python benchmarks/bench_vocabulary.py --reference 120  # + long exact references
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from torchballet.learn.quantize import SYMBOLS  # noqa: E402
from torchballet.learn.vocabulary import (  # noqa: E402
    description_length,
    mdl_vocabulary,
    parse_sentence,
)


def grammar_sentences(
    n_sentences: int, n_alphabet: int, seed: int, min_len: int = 10, max_len: int = 40
) -> tuple[list[str], list[str]]:
    """Sentences from a random word grammar; returns (sentences, grammar words)."""
    rng = random.Random(seed)
    alpha = SYMBOLS[:n_alphabet]
    n_words = max(4, n_alphabet // 2)
    words: list[str] = []
    while len(words) < n_words:
        length = rng.randint(2, 5)
        w = rng.choice(alpha)
        while len(w) < length:
            c = rng.choice(alpha)
            if c != w[-1]:
                w += c
        if w not in words:
            words.append(w)
    trans = [[rng.random() ** 3 for _ in words] for _ in words]
    sentences = []
    for _ in range(n_sentences):
        target = rng.randint(min_len, max_len)
        cur = rng.randrange(len(words))
        s = words[cur]
        while len(s) < target:
            for _ in range(100):
                nxt = rng.choices(range(len(words)), weights=trans[cur])[0]
                if words[nxt][0] != s[-1]:
                    break
            else:
                break
            s += words[nxt]
            cur = nxt
        sentences.append(s)
    return sentences, words


class _Timeout(Exception):
    pass


def exhaustive_baseline(sentences: list[str], time_cap: float) -> tuple[float | None, float]:
    """Plain exhaustive search over segmentations; (best DL or None if capped, seconds)."""
    t0 = time.perf_counter()
    best = [math.inf]
    parse: list[list[str]] = [[] for _ in sentences]
    words: dict[str, int] = {}
    calls = [0]

    def rec(i: int, pos: int) -> None:
        calls[0] += 1
        if calls[0] % 2048 == 0 and time.perf_counter() - t0 > time_cap:
            raise _Timeout
        if i == len(sentences):
            best[0] = min(best[0], description_length(parse))
            return
        s = sentences[i]
        if pos == len(s):
            rec(i + 1, 0)
            return
        for j in range(pos + 1, len(s) + 1):
            w = s[pos:j]
            if w not in words and any(w in v or v in w for v in words):
                continue
            words[w] = words.get(w, 0) + 1
            parse[i].append(w)
            rec(i, j)
            parse[i].pop()
            words[w] -= 1
            if words[w] == 0:
                del words[w]

    try:
        rec(0, 0)
    except _Timeout:
        return None, time.perf_counter() - t0
    return best[0], time.perf_counter() - t0


def ballet_sentences(n_sequences: int, seed: int) -> list[str]:
    """Symbol sentences of both arms of a seeded synthetic ballet."""
    import torch

    from torchballet.data.synthetic import synthetic_ballet
    from torchballet.learn.quantize import symbolize

    clips = synthetic_ballet(n_sequences, fps=25.0, seed=seed)
    seqs = [c.angles[:, a] for c in clips for a in range(2)]
    return symbolize(seqs, generator=torch.Generator().manual_seed(0)).sentences


def cmu05_sentences() -> tuple[list[str] | None, str]:
    """Symbol sentences of the CMU subject 05 trials at 25 fps, or (None, reason)."""
    import torch

    from torchballet.data import load_amc
    from torchballet.learn.quantize import symbolize

    cmu = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
    trials = sorted(cmu.glob("05_*.amc"))
    if not (cmu / "05.asf").exists() or not trials:
        return None, f"no CMU subject 05 files under {cmu}"
    clips = [load_amc(cmu / "05.asf", t).resample(25.0) for t in trials]
    seqs = [c.angles[:, a] for c in clips for a in range(2)]
    return symbolize(seqs, generator=torch.Generator().manual_seed(0)).sentences, ""


def real_row(name: str, sentences: list[str], reference: float | None) -> dict[str, object]:
    """Default screened search on real sentences, against one-letter / sentence / exact DL."""
    t0 = time.perf_counter()
    voc = mdl_vocabulary(sentences)
    dt = time.perf_counter() - t0
    one = description_length([list(x) for x in sentences])
    row: dict[str, object] = {
        "input": name,
        "sentences": len(sentences),
        "letters": sum(map(len, sentences)),
        "symbols": len(set("".join(sentences))),
        "screened": {
            "seconds": round(dt, 4),
            "description_length": round(voc.description_length, 4),
            "n_words": len(voc.words),
            "longest_word": max(map(len, voc.words)),
            "nodes": voc.nodes,
            "complete": voc.complete,
        },
        "one_letter_description_length": round(one, 4),
        "screened_over_one_letter": round(voc.description_length / one, 4),
        "whole_sentences_description_length": round(
            description_length([[x] for x in sentences]), 4
        ),
    }
    if reference is not None:
        t0 = time.perf_counter()
        ref = mdl_vocabulary(sentences, screening=False, time_limit=reference)
        row["reference_exact"] = {
            "time_limit_s": reference,
            "seconds": round(time.perf_counter() - t0, 4),
            "description_length": round(ref.description_length, 4),
            "n_words": len(ref.words),
            "complete": ref.complete,
        }
    return row


def run_case(sentences: list[str], screening: bool, time_limit: float) -> dict[str, object]:
    t0 = time.perf_counter()
    voc = mdl_vocabulary(sentences, screening=screening, time_limit=time_limit)
    dt = time.perf_counter() - t0
    return {
        "screening": screening,
        "seconds": round(dt, 4),
        "complete": voc.complete,
        "nodes": voc.nodes,
        "description_length": round(voc.description_length, 4),
        "n_words": len(voc.words),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grid, short caps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=None, help="cap per search (s)")
    ap.add_argument("--baseline-cap", type=float, default=None, help="cap per baseline (s)")
    ap.add_argument(
        "--reference", type=float, default=None, help="also run the exact search this long (s)"
    )
    ap.add_argument("--no-real", action="store_true", help="skip the real-sentence rows")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    if args.quick:
        n_sents, alphabets = [5, 10], [8, 21]
        limit = args.time_limit or 2.0
        cap = args.baseline_cap or 1.0
    else:
        n_sents, alphabets = [5, 10, 20, 40], [8, 14, 21]
        limit = args.time_limit or 10.0
        cap = args.baseline_cap or 5.0
    results = []
    # Small inputs on which the exhaustive baseline finishes: speed and optimum agree.
    for n, a in [(2, 4), (3, 4), (3, 6)]:
        sents, _ = grammar_sentences(n, a, args.seed, min_len=5, max_len=9)
        base, base_s = exhaustive_baseline(sents, cap)
        row = {
            "n_sentences": n,
            "alphabet": a,
            "letters": sum(map(len, sents)),
            "baseline": {
                "seconds": round(base_s, 4),
                "finished": base is not None,
                "description_length": None if base is None else round(base, 4),
            },
            "mdl": [run_case(sents, s, limit) for s in (True, False)],
        }
        results.append(row)
    for n in n_sents:
        for a in alphabets:
            sents, words = grammar_sentences(n, a, args.seed)
            grammar_dl: float | None = None
            parses = [parse_sentence(s, words) for s in sents]
            if all(p is not None for p in parses):
                grammar_dl = round(description_length([p for p in parses if p is not None]), 4)
            base, base_s = exhaustive_baseline(sents, cap) if n <= 5 else (None, None)
            row = {
                "n_sentences": n,
                "alphabet": a,
                "letters": sum(map(len, sents)),
                "grammar_words_description_length": grammar_dl,
                "one_letter_description_length": round(
                    description_length([list(x) for x in sents]), 4
                ),
                "baseline": None
                if base_s is None
                else {
                    "seconds": round(base_s, 4),
                    "finished": base is not None,
                    "description_length": None if base is None else round(base, 4),
                },
                "mdl": [run_case(sents, s, limit) for s in (True, False)],
            }
            results.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    real: list[dict[str, object]] = []
    real_skipped: list[str] = []
    if not args.no_real:
        sizes = (
            [(1000, 4), (1000, 10)]
            if args.quick
            else [(seed, n) for seed in (1000, 1001, 1002) for n in (5, 10, 20)]
        )
        for seed, n in sizes:
            row = real_row(
                f"synthetic_ballet(n={n}, seed={seed})", ballet_sentences(n, seed), args.reference
            )
            real.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
        cmu, why = cmu05_sentences()
        if cmu is None:
            real_skipped.append(f"cmu05: {why}")
        else:
            row = real_row("cmu 05_02..05_08 at 25 fps", cmu, args.reference)
            real.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    doc = {
        "benchmark": "mdl_vocabulary",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "quick": args.quick,
        "seed": args.seed,
        "search_time_limit_s": limit,
        "baseline_time_cap_s": cap,
        "note": "complete=false: the time limit stopped the search (best found so far).",
        "results": results,
        "real": real,
        "real_skipped": real_skipped,
    }
    print(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
