"""The text vocabulary of a run: a BPE tokenizer trained on train text only.

One tokenizer serves every network that reads language (separator, skill prior, the skill
encoder's optional goal input) and the describer when it is trained from scratch. It is
trained with the ``tokenizers`` library on the goals and instructions of the *training* split
that the run may see (goals of every episode, instructions of the annotated subset), saved
in the run folder as JSON and wrapped as a ``transformers`` fast tokenizer for T5.

Conventions (T5's): ``<pad>`` is id 0, ``</s>`` (end of sequence, appended to every encoded
text) id 1, ``<unk>`` id 2; ``<eop>`` (id 3) is the describer's end-of-plan marker. Text is
NFKC-normalised, lower-cased and has its runs of white space collapsed, so decoding gives back
the normalised text (``normalize_text``) exactly.
"""

from __future__ import annotations

import os
import re
import string
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from tokenizers import Regex, Tokenizer, decoders, models, normalizers, pre_tokenizers, processors
from tokenizers.trainers import BpeTrainer
from transformers import PreTrainedTokenizerFast

PAD, EOS, UNK, END_OF_PLAN = "<pad>", "</s>", "<unk>", "<eop>"
SPECIAL_TOKENS = (PAD, EOS, UNK, END_OF_PLAN)
_ALPHABET = list(string.ascii_lowercase + string.digits + ".,;:!?'\"-()/&")


class TextError(ValueError):
    """A tokenizer file cannot be read, or there is no text to train on."""


def normalize_text(text: str) -> str:
    """The form in which text is compared: lower case, single spaces, no outer spaces."""
    return re.sub(r"\s+", " ", text).strip().lower()


def train_tokenizer(texts: Iterable[str], vocab_size: int) -> PreTrainedTokenizerFast:
    """A BPE tokenizer of at most ``vocab_size`` tokens trained on ``texts``."""
    texts = [t for t in texts if t and t.strip()]
    if not texts:
        raise TextError("no text to train the tokenizer on")
    tokenizer = Tokenizer(models.BPE(unk_token=UNK))
    tokenizer.normalizer = normalizers.Sequence(
        [
            normalizers.NFKC(),
            normalizers.Lowercase(),
            normalizers.Replace(Regex(r"\s+"), " "),
            normalizers.Strip(),
        ]
    )
    tokenizer.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.Metaspace(), pre_tokenizers.Punctuation()]
    )
    tokenizer.decoder = decoders.Metaspace()
    trainer = BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=list(SPECIAL_TOKENS),
        initial_alphabet=_ALPHABET,
        min_frequency=2,
        show_progress=False,
    )
    tokenizer.train_from_iterator(texts, trainer)
    tokenizer.post_processor = processors.TemplateProcessing(
        single=f"$A {EOS}", special_tokens=[(EOS, tokenizer.token_to_id(EOS))]
    )
    return _wrap(tokenizer)


def save_tokenizer(tokenizer: PreTrainedTokenizerFast, path: str | Path) -> Path:
    """Write the tokenizer's JSON to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        tokenizer.backend_tokenizer.save(temp)
        os.replace(temp, path)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise
    return path


def load_tokenizer(path: str | Path) -> PreTrainedTokenizerFast:
    """Read a tokenizer written by ``save_tokenizer``."""
    path = Path(path)
    if not path.is_file():
        raise TextError(f"{path}: no tokenizer file")
    try:
        tokenizer = Tokenizer.from_file(str(path))
    except Exception as error:  # the tokenizers library raises plain Exceptions
        raise TextError(f"{path}: not a tokenizer JSON file: {error}") from error
    if any(tokenizer.token_to_id(t) is None for t in SPECIAL_TOKENS):
        raise TextError(f"{path}: tokenizer lacks the special tokens {SPECIAL_TOKENS}")
    return _wrap(tokenizer)


def _wrap(tokenizer: Tokenizer) -> PreTrainedTokenizerFast:
    return PreTrainedTokenizerFast(
        tokenizer_object=tokenizer,
        pad_token=PAD,
        eos_token=EOS,
        unk_token=UNK,
        additional_special_tokens=[END_OF_PLAN],
    )


def encode_texts(
    tokenizer: PreTrainedTokenizerFast, texts: Sequence[str], max_tokens: int
) -> list[list[int]]:
    """Token ids of each text (ending with ``</s>``), cut to ``max_tokens``."""
    ids = tokenizer(list(texts), add_special_tokens=True)["input_ids"]
    return [row[: max_tokens - 1] + row[-1:] if len(row) > max_tokens else row for row in ids]
