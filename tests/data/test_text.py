"""The run's tokenizer: trained on given text, saved and loaded, T5 conventions."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.data.text import (
    END_OF_PLAN,
    TextError,
    encode_texts,
    load_tokenizer,
    normalize_text,
    save_tokenizer,
    train_tokenizer,
)

TEXTS = ["Go to the microwave.", "Pick up the apple on the counter.", "Heat an apple."] * 4


def test_special_tokens_follow_t5() -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    assert (tokenizer.pad_token_id, tokenizer.eos_token_id, tokenizer.unk_token_id) == (0, 1, 2)
    assert tokenizer.convert_tokens_to_ids(END_OF_PLAN) == 3
    ids = tokenizer("go to the microwave")["input_ids"]
    assert ids[-1] == 1 and 2 not in ids


def test_decoding_gives_back_the_normalised_text() -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    for text in ["Go  to the   Microwave.", "pick up the apple"]:
        ids = tokenizer(text)["input_ids"]
        assert tokenizer.decode(ids, skip_special_tokens=True) == normalize_text(text)


def test_unseen_words_are_spelled_from_the_alphabet() -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    ids = tokenizer("zebra")["input_ids"]
    assert tokenizer.unk_token_id not in ids
    assert tokenizer.decode(ids, skip_special_tokens=True) == "zebra"


def test_vocabulary_comes_from_the_training_text_only() -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    assert tokenizer.tokenize("microwave") == ["▁microwave"]
    assert len(tokenizer.tokenize("refrigerator")) > 3


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    path = save_tokenizer(tokenizer, tmp_path / "run" / "tokenizer.json")
    again = load_tokenizer(path)
    assert again("heat an apple")["input_ids"] == tokenizer("heat an apple")["input_ids"]
    assert len(again) == len(tokenizer)
    assert [p.name for p in path.parent.iterdir()] == ["tokenizer.json"]


def test_bad_files_and_empty_text_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(TextError, match="no tokenizer file"):
        load_tokenizer(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(TextError, match="not a tokenizer JSON"):
        load_tokenizer(tmp_path / "bad.json")
    with pytest.raises(TextError, match="no text"):
        train_tokenizer(["", "  "], 100)


def test_encode_texts_cuts_long_texts_but_keeps_the_end_token() -> None:
    tokenizer = train_tokenizer(TEXTS, 300)
    ids = encode_texts(tokenizer, ["pick up the apple on the counter . " * 5], 8)[0]
    assert len(ids) == 8 and ids[-1] == tokenizer.eos_token_id
