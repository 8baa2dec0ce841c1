"""The T5 describer: inputs, targets with end of plan, training, greedy planning, spec files."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from slhsp.config import DescriberConfig
from slhsp.data.text import END_OF_PLAN, train_tokenizer
from slhsp.envs.grounding import Grounding
from slhsp.models.describer import Describer, describer_input

PLAN = ["go to the microwave", "open the microwave", "put the apple in the microwave"]
SMALL = DescriberConfig(
    d_model=32, n_layers=1, n_heads=2, d_ff=64, dropout=0.0, max_input_tokens=40
)


def _describer(config: DescriberConfig = SMALL) -> Describer:
    torch.manual_seed(0)
    tokenizer = train_tokenizer([*PLAN, "heat an apple", "cool a mug"] * 5, 200)
    return Describer.build(config, tokenizer)


def fit(
    describer: Describer,
    inputs: list[list[int]],
    targets: list[list[int]],
    steps: int = 60,
    lr: float = 1e-2,
) -> None:
    """Full-batch AdamW steps on (input, target) pairs."""
    batch = describer.collate_texts(inputs, targets)
    optimizer = torch.optim.AdamW(describer.parameters(), lr=lr)
    for _ in range(steps):
        out = describer.loss(describer(**batch), batch["labels"])
        optimizer.zero_grad()
        (out.total / out.count).backward()
        optimizer.step()


def test_input_joins_goal_step_last_and_earlier_instructions() -> None:
    assert describer_input("heat an apple", []) == (
        "goal: heat an apple step: 1 last: none earlier: none"
    )
    assert describer_input("g", ["a", "b", "c"]) == "goal: g step: 4 last: c earlier: a ; b"
    assert describer_input("g", ["c"], dropped=2) == "goal: g step: 4 last: c earlier: none"


def test_grounded_input_marks_each_instruction_and_adds_the_summary() -> None:
    grounding = Grounding(("ok", "failed"), ("apple on counter", "fridge"), "mug")
    assert describer_input("g", ["a", "b"], grounding=grounding) == (
        "goal: g step: 3 last: b (failed) earlier: a holding: mug seen: apple on counter , fridge"
    )
    # dropped instructions keep the verdicts of the ones left in line
    assert describer_input("g", ["b"], dropped=1, grounding=grounding).startswith(
        "goal: g step: 3 last: b (failed) earlier: none"
    )
    grounded = _describer(SMALL.model_copy(update={"grounded": True, "max_input_tokens": 80}))
    plain = _describer()
    goal = "heat an apple"
    assert grounded.input_ids(goal, PLAN[:1]) != plain.input_ids(goal, PLAN[:1])
    # a paper describer ignores any grounding
    assert plain.input_ids("g", ["a"], grounding) == plain.input_ids("g", ["a"])


def test_grounded_describer_learns_to_retry_a_failed_instruction() -> None:
    describer = _describer(SMALL.model_copy(update={"grounded": True, "max_input_tokens": 80}))
    done = Grounding(("ok",), ("apple on counter",), None)
    failed = Grounding(("failed",), ("apple on counter",), None)
    cases = [(done, PLAN[1]), (failed, PLAN[0])]
    inputs = [describer.input_ids("heat an apple", PLAN[:1], g) for g, _ in cases]
    # (lr 1e-2 gave another optimum on one torch thread than on two)
    fit(describer, inputs, [describer.target_ids(t) for _, t in cases], steps=400, lr=3e-3)
    written = describer.eval().next_instructions(
        ["heat an apple"] * 2, [PLAN[:1]] * 2, groundings=[done, failed]
    )
    assert written == [PLAN[1], PLAN[0]]


def test_a_text_to_avoid_gives_the_next_best_candidate_instead() -> None:
    describer = _describer()
    inputs = [describer.input_ids("heat an apple", PLAN[:1])]
    fit(describer, inputs, [describer.target_ids(PLAN[1])], steps=200)
    describer.eval()
    assert describer.next_instructions(["heat an apple"], [PLAN[:1]]) == [PLAN[1]]
    other = describer.next_instructions(
        ["heat an apple", "heat an apple"], [PLAN[:1], PLAN[:1]], avoid=[PLAN[1], PLAN[2]]
    )
    assert other[0] != PLAN[1]  # another candidate, or the end of the plan
    assert other[1] == PLAN[1]  # a text it did not write is no reason to change


def test_long_inputs_drop_the_oldest_instructions_first() -> None:
    describer = _describer(SMALL.model_copy(update={"max_input_tokens": 32}))
    ids = describer.input_ids("heat an apple", PLAN * 3)
    text = describer.tokenizer.decode(ids, skip_special_tokens=True)
    assert len(ids) <= 32 and text.startswith("goal: heat an apple step: 10")
    assert "last: put the apple in the microwave" in text


def test_logits_and_loss_are_the_t5s_own_on_the_real_target_tokens() -> None:
    """The forward projects only the real target tokens onto the vocabulary: the same logits,
    loss and accuracies as the T5's full teacher-forced output with its padding dropped."""
    import torch.nn.functional as F

    describer = _describer()
    targets = [describer.target_ids(t) for t in (PLAN[0], PLAN[2], None)]
    inputs = [describer.input_ids("heat an apple", PLAN[:j]) for j in range(3)]
    fit(describer, inputs, targets, steps=8)  # partly trained: some tokens right, some wrong
    describer.eval()
    batch = describer.collate_texts(inputs, targets)
    labels = batch["labels"]
    assert (labels == -100).any()  # the batch has padding to drop
    real = labels != -100
    decoder_ids = describer.model.prepare_decoder_input_ids_from_labels(labels=labels)
    full = describer.model(
        batch["input_ids"], batch["attention_mask"], decoder_input_ids=decoder_ids
    ).logits
    logits = describer(**batch)
    assert logits.shape == (int(real.sum()), full.shape[-1])
    torch.testing.assert_close(logits, full[real])
    out = describer.loss(logits, labels)
    expected = F.cross_entropy(full.transpose(1, 2), labels, ignore_index=-100, reduction="sum")
    torch.testing.assert_close(out.total, expected)
    right = (full.argmax(-1) == labels) & real
    assert int(out.metrics["token_accuracy"]) == int(right.sum())
    whole = (right | ~real).all(-1)
    assert out.metrics["sequence_accuracy"] == (whole.sum(), 3.0)


def test_end_of_plan_target_is_its_own_token() -> None:
    describer = _describer()
    assert describer.target_ids(None) == [describer.end_id, describer.eos_id]
    assert describer.tokenizer.convert_ids_to_tokens(describer.end_id) == END_OF_PLAN


def test_trained_describer_writes_the_plan_and_ends_it() -> None:
    describer = _describer()
    inputs = [describer.input_ids("heat an apple", PLAN[:j]) for j in range(4)]
    fit(describer, inputs, [describer.target_ids(PLAN[j] if j < 3 else None) for j in range(4)])
    describer.eval()
    produced = describer.next_instructions(["heat an apple"] * 4, [PLAN[:j] for j in range(4)])
    assert produced == [*PLAN, None]


def test_spec_round_trip_rebuilds_the_same_network(tmp_path: Path) -> None:
    describer = _describer()
    describer.save_spec(tmp_path / "spec")
    again = Describer.from_spec(tmp_path / "spec", SMALL)
    again.load_state_dict(describer.state_dict())
    assert again.end_id == describer.end_id
    assert again.input_ids("heat an apple", PLAN[:1]) == describer.input_ids(
        "heat an apple", PLAN[:1]
    )
    with pytest.raises(FileNotFoundError, match="no describer spec"):
        Describer.from_spec(tmp_path / "missing", SMALL)


def test_missing_pretrained_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    config = SMALL.model_copy(update={"pretrained": str(tmp_path / "t5-small")})
    with pytest.raises(FileNotFoundError, match="not a local T5 folder"):
        _describer(config)


def test_a_local_pretrained_t5_is_fine_tuned_with_its_own_tokenizer(tmp_path: Path) -> None:
    from tokenizers import Tokenizer, models, pre_tokenizers
    from tokenizers.trainers import WordLevelTrainer
    from transformers import PreTrainedTokenizerFast, T5Config, T5ForConditionalGeneration

    words = Tokenizer(models.WordLevel(unk_token="<unk>"))
    words.pre_tokenizer = pre_tokenizers.Whitespace()
    words.train_from_iterator(PLAN * 3, WordLevelTrainer(special_tokens=["<pad>", "</s>", "<unk>"]))
    own = PreTrainedTokenizerFast(
        tokenizer_object=words, pad_token="<pad>", eos_token="</s>", unk_token="<unk>"
    )
    folder = tmp_path / "t5-local"
    own.save_pretrained(str(folder))
    t5 = T5Config(
        vocab_size=len(own), d_model=16, d_kv=8, d_ff=32, num_layers=1, num_heads=2,
        pad_token_id=0, eos_token_id=1, decoder_start_token_id=0,
    )  # fmt: skip
    T5ForConditionalGeneration(t5).save_pretrained(str(folder))
    describer = _describer(SMALL.model_copy(update={"pretrained": str(folder)}))
    assert len(describer.tokenizer) == len(own) + 1  # <eop> added
    assert describer.model.get_input_embeddings().num_embeddings == len(describer.tokenizer)
    batch = describer.collate_texts(
        [describer.input_ids("heat an apple", [])], [describer.target_ids(None)]
    )
    out = describer.loss(describer(**batch), batch["labels"])
    assert torch.isfinite(out.total) and int(out.count) == 2
    describer.save_spec(tmp_path / "spec")
    again = Describer.from_spec(tmp_path / "spec", SMALL)
    assert again.end_id == describer.end_id and len(again.tokenizer) == len(describer.tokenizer)


def test_delexicalised_describer_writes_the_plan_of_an_object_it_never_saw() -> None:
    from slhsp.envs.alfred.lexicon import LEXICON

    config = SMALL.model_copy(update={"delexicalize": True})
    torch.manual_seed(0)
    words = ["heat an apple", "heat a mug", "pick up the apple", "pick up the mug", "tomato"]
    describer = Describer.build(config, train_tokenizer(words * 5, 200))
    describer.lexicon = LEXICON
    placeholder = describer.tokenizer.convert_tokens_to_ids("<o1>")
    goals = ["heat an apple", "heat a mug"]
    targets = [describer.target_ids(f"pick up the {g.split()[-1]}", g) for g in goals]
    # one target for both goals: the object is a placeholder
    assert targets[0] == targets[1] and placeholder in targets[0]
    fit(describer, [describer.input_ids(g, []) for g in goals], targets, steps=120)
    written = describer.eval().next_instructions(["heat a tomato", "heat an apple"], [[], []])
    assert written == ["pick up the tomato", "pick up the apple"]
    describer.names_objects = True  # plans in templates: the class's name, not the goal's words
    assert describer.next_instructions(["heat a tomatoes"], [[]]) == ["pick up the tomato"]
    describer.names_objects = False
    # a goal with no slot ("the lamp" may be either lamp): its placeholders are never written
    # (unfilled, they would leave "pick up the" with no object)
    unslotted = describer.next_instructions(["heat the lamp"], [[]])[0]
    assert unslotted is None or ("<o1>" not in unslotted and unslotted != "pick up the")
    # without its environment's lexicon it cannot read a goal
    describer.lexicon = None
    with pytest.raises(RuntimeError, match="lexicon"):
        describer.input_ids("heat an apple", [])


@pytest.mark.parametrize(("step_texts", "names"), [("templates", True), ("annotations", False)])
def test_a_run_gives_its_describer_the_environment_and_how_its_plans_name_objects(
    step_texts: str, names: bool
) -> None:
    from slhsp.config import load_config
    from slhsp.envs.alfred.lexicon import LEXICON
    from slhsp.training.run import attach_environment, environment_spaces

    config = load_config("cpu", [f"data.step_texts={step_texts}"])
    describer = _describer()
    attach_environment(describer, config, environment_spaces("alfred").observation)
    assert describer.lexicon is LEXICON and describer.names_objects is names
    assert describer.observation_reader is not None
