"""`parse`: a spoken command into object, part and holder."""

from __future__ import annotations

import json
import sys


def add(verbs) -> None:
    """The `parse` verb's flags."""
    parse_verb = verbs.add_parser("parse", help="parse a command into object, part and holder",
                                  description="Parse a spoken command (as text, or --wav with a speech model) "
                                              "and print {\"object\", \"part\", \"holder\"} as JSON, null where "
                                              "absent. Exit status 1 and a one-line reason when no object is found.")
    parse_verb.add_argument("text", nargs="*", help="the command, e.g. \"hand me the mug by the handle\"")
    parse_verb.add_argument("--qa-model", metavar="PATH_OR_ID",
                            help="find the object with an extractive QA model (transformers) instead of the rules")
    parse_verb.add_argument("--wav", metavar="FILE", help="transcribe this recording first (Whisper base, the speech "
                                                          "extra; or --speech-model)")
    parse_verb.add_argument("--speech-model", metavar="PATH", help="a speech model folder in place of Whisper base: "
                                                                   "CTranslate2 Whisper (model.bin) or transformers CTC")
    parse_verb.set_defaults(func=run)



def run(args) -> int:
    from handover_drake.perception.language import SpacyCommandParser

    finder = None
    if args.qa_model:
        from handover_drake.perception.language import QuestionAnsweringObjectFinder
        finder = QuestionAnsweringObjectFinder(args.qa_model)
    text = " ".join(args.text)
    if args.wav:
        from handover_drake.perception.speech import SpeechError, transcribe
        try:
            text = transcribe(args.wav, args.speech_model)
        except SpeechError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f'heard: "{text}"', file=sys.stderr)
    command = SpacyCommandParser(finder)(text)
    print(json.dumps(command.as_dict()))
    if command.object is None:
        print(f"no object: {command.reason}", file=sys.stderr)
        return 1
    return 0


