"""Language parsing: the paper's Table 2, a corpus of varied commands, bad input, the system and CLI."""

from pathlib import Path

import pytest
import yaml
from conftest import optional_missing

from handover_drake.perception.language import ParsedCommand, parse

TABLE_2 = [
    ("Give me the wooden hammer.", "wooden hammer", None, None),
    ("Hand over the cup to me.", "cup", None, None),
    ("Pass the toy plane over.", "toy plane", None, None),
    ("I want the orange", "orange", None, None),
    ("Hand me the mustard bottle by grabbing the tip.", "mustard bottle", "tip", "robot"),
    ("Grab the screwdriver's shaft.", "screwdriver", "shaft", "robot"),
    ("Deliver me the frying pan so I can hold the handle.", "frying pan", "handle", "human"),
    ("I want to hold the apple by the stem.", "apple", "stem", "human"),
    ("Give me the knife by its handle.", "knife", "handle", "human"),
]
CORPUS = yaml.safe_load((Path(__file__).parent / "data" / "commands.yaml").read_text())


@pytest.mark.parametrize("text, obj, part, holder", TABLE_2)
def test_the_papers_table_2(text, obj, part, holder):
    command = parse(text)
    assert (command.object, command.part, command.holder) == (obj, part, holder)


def test_corpus_accuracy_per_field_is_at_least_95_percent():
    assert len(CORPUS) >= 80
    hits = {"object": 0, "part": 0, "holder": 0}
    misses = []
    for text, obj, part, holder in CORPUS:
        command = parse(text)
        got = (command.object, command.part, command.holder)
        for field, want, have in zip(hits, (obj, part, holder), got):
            hits[field] += want == have
        if got != (obj, part, holder):
            misses.append(f"{text!r}: got {got}, want {(obj, part, holder)}")
    accuracy = {field: count / len(CORPUS) for field, count in hits.items()}
    print(f"corpus of {len(CORPUS)}: " + ", ".join(f"{k} {v:.1%}" for k, v in accuracy.items()))
    print("\n".join(misses))
    assert min(accuracy.values()) >= 0.95, misses


@pytest.mark.parametrize("text, obj, part, holder", [
    ("Hand me the stapler.", "stapler", None, None),
    ("Give me the cereal box, I want to hold the top.", "cereal box", "top", "human"),
    ("Pass me the rubber duck by its head.", "rubber duck", "head", "human"),
    ("Could you grab the tissue box by its side?", "tissue box", "side", "robot"),
    ("Hand me the mug on the left side.", "mug", None, None),           # a place, not a part
    ("Hand me the mug on the other side.", "mug", None, None),
    ("Please give me the open box.", "open box", None, None),
    ("Put the red box next to the mug.", "red box", None, None),
    ("Give me the one on the top.", None, None, None),                  # no object named: gaze chooses
    ("Give me that one.", None, None, None),
    ("Give me that one, I want to hold the handle.", None, "handle", "human"),   # shown, not named: a part alone
    ("Hand me this by the lid.", None, "lid", "human"),
    ("Grab that one by the handle.", None, "handle", "robot"),
    ("I need the blade; grab it by the handle.", "blade", "handle", "robot"),   # "it" is the named one
])
def test_any_noun_phrase_is_the_object_catalog_word_or_not(text, obj, part, holder):
    command = parse(text)
    assert (command.object, command.part, command.holder) == (obj, part, holder)


def test_lower_case_speech_without_punctuation_parses_like_text():
    for text, obj, part, holder in TABLE_2:
        spoken = text.lower().replace(".", "").replace("'s", "s'") if "'s" not in text else text.lower().rstrip(".")
        command = parse(spoken)
        assert command.object == obj, spoken


@pytest.mark.parametrize("text", ["", "   ", "\n\t", "asdf qwer zxcv", "hello there", "!!!???", "12345",
                                  "x" * 10_000, "give " * 3000, None, 42])
def test_bad_input_is_a_command_without_object_and_a_reason(text):
    command = parse(text)
    assert isinstance(command, ParsedCommand)
    if text in ("", "   ", "\n\t", "asdf qwer zxcv", "!!!???", "12345", None, 42, "hello there"):
        assert command.object is None and command.reason


def test_command_parser_system_parses_only_when_the_utterance_changes():
    from handover_drake.systems.command_parser import CommandParser
    calls = []

    def counting(text):
        calls.append(text)
        return parse(text)

    system = CommandParser(counting)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, "")
    assert system.GetOutputPort("command").Eval(context).object is None
    system.get_input_port(0).FixValue(context, "Give me the knife by its handle.")
    for _ in range(3):
        command = system.GetOutputPort("command").Eval(context)
    system.get_input_port(0).FixValue(context, "Give me the knife by its handle.")
    command = system.GetOutputPort("command").Eval(context)
    assert (command.object, command.part, command.holder) == ("knife", "handle", "human")
    system.get_input_port(0).FixValue(context, "hand me the mug")
    assert system.GetOutputPort("command").Eval(context).object == "mug"
    assert calls == ["Give me the knife by its handle.", "hand me the mug"]


def tiny_qa_model(folder):
    """A randomly initialised RoBERTa QA model and a word-level tokenizer, saved offline."""
    import torch
    from tokenizers import Tokenizer, models, pre_tokenizers, processors, trainers
    from transformers import (
        PreTrainedTokenizerFast,
        RobertaConfig,
        RobertaForQuestionAnswering,
    )
    torch.manual_seed(0)
    tokenizer = Tokenizer(models.WordLevel(unk_token="<unk>"))
    tokenizer.pre_tokenizer = pre_tokenizers.Whitespace()
    tokenizer.train_from_iterator([row[0] for row in CORPUS] + ["What object ?"], trainers.WordLevelTrainer(
        special_tokens=["<pad>", "<s>", "</s>", "<unk>", "<mask>"]))
    tokenizer.post_processor = processors.TemplateProcessing(
        single="<s> $A </s>", pair="<s> $A </s> </s> $B </s>",
        special_tokens=[("<s>", tokenizer.token_to_id("<s>")), ("</s>", tokenizer.token_to_id("</s>"))])
    fast = PreTrainedTokenizerFast(tokenizer_object=tokenizer, bos_token="<s>", eos_token="</s>", unk_token="<unk>",
                                   pad_token="<pad>", mask_token="<mask>")
    config = RobertaConfig(vocab_size=fast.vocab_size + 2, hidden_size=16, num_hidden_layers=1, num_attention_heads=2,
                           intermediate_size=32, max_position_embeddings=128, pad_token_id=0)
    RobertaForQuestionAnswering(config).save_pretrained(folder)
    fast.save_pretrained(folder)


def test_question_answering_backend_runs_a_tiny_model_from_a_path(tmp_path):
    from handover_drake.perception.language import (
        QuestionAnsweringObjectFinder,
        SpacyCommandParser,
    )
    tiny_qa_model(tmp_path)
    finder = QuestionAnsweringObjectFinder(str(tmp_path))
    text = "give me the red mug by the handle"
    answer = finder.answer(text)
    assert answer and answer in text                    # an extractive span of the command
    command = SpacyCommandParser(finder)(text)
    assert command.object is not None and command.object in text
    assert command.part != command.object
    with pytest.raises(RuntimeError, match="not found"):
        QuestionAnsweringObjectFinder(str(tmp_path / "missing"))


def test_speech_hook_transcribes_a_wav_with_a_tiny_ctc_model(tmp_path):
    import json as json_module
    import wave

    import numpy as np
    import torch
    from transformers import (
        Wav2Vec2Config,
        Wav2Vec2CTCTokenizer,
        Wav2Vec2FeatureExtractor,
        Wav2Vec2ForCTC,
    )

    from handover_drake.perception.speech import SpeechError, transcribe
    torch.manual_seed(0)
    vocab = {"<pad>": 0, "<unk>": 1, "|": 2, **{c: i + 3 for i, c in enumerate("abcdefghijklmnopqrstuvwxyz'")}}
    (tmp_path / "vocab.json").write_text(json_module.dumps(vocab))
    Wav2Vec2CTCTokenizer(str(tmp_path / "vocab.json")).save_pretrained(tmp_path)
    Wav2Vec2FeatureExtractor().save_pretrained(tmp_path)
    config = Wav2Vec2Config(vocab_size=len(vocab), hidden_size=16, num_hidden_layers=1, num_attention_heads=2,
                            intermediate_size=32, conv_dim=(16, 16), conv_stride=(5, 4), conv_kernel=(10, 4),
                            num_conv_pos_embeddings=8, num_conv_pos_embedding_groups=2)
    Wav2Vec2ForCTC(config).save_pretrained(tmp_path)
    recording = tmp_path / "command.wav"
    with wave.open(str(recording), "wb") as handle:     # 0.5 s of a 440 Hz tone at 22.05 kHz
        handle.setnchannels(1)
        handle.setsampwidth(2)
        handle.setframerate(22050)
        tone = (8000 * np.sin(2 * np.pi * 440 * np.arange(11025) / 22050)).astype(np.int16)
        handle.writeframes(tone.tobytes())
    text = transcribe(recording, tmp_path)
    assert isinstance(text, str) and set(text) <= set("abcdefghijklmnopqrstuvwxyz' ")
    assert isinstance(parse(text), ParsedCommand)       # whatever it heard, the parser gives a defined outcome
    with pytest.raises(SpeechError, match="not found"):
        transcribe(tmp_path / "missing.wav", tmp_path)


def test_whisper_base_hears_a_spoken_command_and_the_parser_finds_its_object(capsys):
    # A synthetic voice (espeak-ng, en-us+m3 at 150 words a minute, 16 kHz) saying "Please hand me the banana.";
    # Whisper base through faster-whisper (the speech extra, which scripts/setup.sh installs).
    from pathlib import Path

    from handover_drake.cli import main
    from handover_drake.perception.speech import (
        SpeechError,
        transcribe,
        whisper_model_dir,
    )

    try:
        whisper_model_dir()
    except SpeechError as error:
        optional_missing(str(error))
    recording = Path(__file__).parent / "data" / "hand_me_the_banana.wav"
    text = transcribe(recording)
    assert text.lower().strip(" .") == "please hand me the banana"
    assert parse(text).object == "banana"
    assert main(["parse", "--wav", str(recording)]) == 0
    out = capsys.readouterr()
    assert '"object": "banana"' in out.out and "heard:" in out.err


STORE_PROBE = """
import json, sys
if sys.argv[1] == "without-spacy":
    sys.modules["spacy"] = None                  # importing spaCy fails
from handover_drake.perception.language import parse_cached
print(json.dumps([vars(parse_cached(text)) for text in sys.argv[2:]]), "spacy" in sys.modules and sys.modules["spacy"] is not None)
"""


def run_store_probe(cache, mode: str, *texts: str) -> tuple[list[dict], bool]:
    import json
    import os
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", STORE_PROBE, mode, *texts], capture_output=True, text=True,
                          env={**os.environ, "HANDOVER_DRAKE_CACHE": str(cache)}, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    parses, loaded = done.stdout.rsplit(" ", 1)
    return json.loads(parses), loaded.strip() == "True"


def test_a_command_parsed_once_on_a_machine_is_read_back_the_same_without_loading_spacy(tmp_path):
    texts = ("Deliver me the frying pan so I can hold the handle.", "Give me the knife by its handle.", "")
    first, loaded = run_store_probe(tmp_path, "with-spacy", *texts)
    assert loaded and [(p["object"], p["part"], p["holder"]) for p in first] == \
        [("frying pan", "handle", "human"), ("knife", "handle", "human"), (None, None, None)]
    again, loaded = run_store_probe(tmp_path, "without-spacy", *texts)
    assert again == first and not loaded
    assert len(list((tmp_path / "parses").glob("*.json"))) == 1


def test_the_parse_store_follows_the_parsers_code_models_and_catalog_and_survives_a_broken_file(tmp_path, monkeypatch):
    from handover_drake.perception import language

    key = language.store_key(b"code", ("spacy==3.8",), {"mug"})
    assert key == language.store_key(b"code", ("spacy==3.8",), {"mug"})
    assert len({key, language.store_key(b"code 2", ("spacy==3.8",), {"mug"}),
                language.store_key(b"code", ("spacy==3.9",), {"mug"}),
                language.store_key(b"code", ("spacy==3.8",), {"mug", "cup"})}) == 4
    monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path))
    language.parse_store.cache_clear()
    try:
        store = language.parse_store()
        store.path.parent.mkdir(parents=True)
        store.path.write_text("{not json")
        language.parse_store.cache_clear()
        broken = language.parse_store()
        assert broken.entries == {} and broken.get("Give me the mug.") is None
        broken.put("Give me the mug.", parse("Give me the mug."))
        language.parse_store.cache_clear()
        assert language.parse_store().get("Give me the mug.") == parse("Give me the mug.")
    finally:
        language.parse_store.cache_clear()
