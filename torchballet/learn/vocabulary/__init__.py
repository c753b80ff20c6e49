"""The MDL vocabulary of the symbol sentences (Zhao, Wang & Shum, Sec. 3.2).

- :mod:`~torchballet.learn.vocabulary.description_length`: the cost of a
  vocabulary and its parses, parsing, validity.
- :mod:`~torchballet.learn.vocabulary.bounds`: the lower bounds of the search.
- :mod:`~torchballet.learn.vocabulary.search`: the branch and bound,
  :func:`mdl_vocabulary`.
- :mod:`~torchballet.learn.vocabulary.screening`: the paper's candidate
  screening and the segment-and-repair heuristic.
"""

from torchballet.learn.vocabulary.description_length import (
    description_length,
    is_valid_vocabulary,
    parse_sentence,
)
from torchballet.learn.vocabulary.search import Vocabulary, mdl_vocabulary

__all__ = [
    "Vocabulary",
    "description_length",
    "is_valid_vocabulary",
    "parse_sentence",
    "mdl_vocabulary",
]
