"""Speech to text (optional, off by default): a WAV recording into the command's text.

The default path takes typed text. With a model, `transcribe` runs a transformers
CTC speech recogniser (the wav2vec2 family: ``AutoModelForCTC`` with its feature
extractor and tokenizer in one folder) on a WAV file, greedy-decoded. Offline,
the model comes from a local folder; nothing is downloaded.
"""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np

SAMPLE_RATE_HZ = 16_000


class SpeechError(RuntimeError):
    """No speech model, a missing file, or audio that cannot be read."""


def read_wav(path: str | Path) -> np.ndarray:
    """Mono float32 samples at 16 kHz from a PCM WAV file."""
    path = Path(path)
    if not path.is_file():
        raise SpeechError(f"recording not found: {path}")
    try:
        with wave.open(str(path), "rb") as handle:
            rate, channels, width = handle.getframerate(), handle.getnchannels(), handle.getsampwidth()
            raw = handle.readframes(handle.getnframes())
    except wave.Error as error:
        raise SpeechError(f"{path}: not a PCM WAV file ({error})") from None
    dtype = {1: np.uint8, 2: np.int16, 4: np.int32}.get(width)
    if dtype is None:
        raise SpeechError(f"{path}: unsupported sample width {width} bytes")
    samples = np.frombuffer(raw, dtype=dtype).astype(np.float32)
    if width == 1:
        samples = samples - 128.0
    samples /= float(2 ** (8 * width - 1))
    if channels > 1:
        samples = samples.reshape(-1, channels).mean(axis=1)
    if rate != SAMPLE_RATE_HZ and len(samples):
        from math import gcd

        from scipy.signal import resample_poly
        divisor = gcd(rate, SAMPLE_RATE_HZ)
        samples = resample_poly(samples, SAMPLE_RATE_HZ // divisor, rate // divisor).astype(np.float32)
    return samples


def transcribe(wav_path: str | Path, model: str | Path | None = None) -> str:
    """The text of a recording, by a CTC speech model from a folder."""
    if model is None:
        raise SpeechError("no speech model: pass a transformers CTC model folder (e.g. --speech-model PATH), "
                          "or give the command as text")
    import torch
    from transformers import AutoFeatureExtractor, AutoModelForCTC, AutoTokenizer
    try:
        extractor = AutoFeatureExtractor.from_pretrained(str(model))
        tokenizer = AutoTokenizer.from_pretrained(str(model))
        network = AutoModelForCTC.from_pretrained(str(model)).eval()
    except OSError as error:
        raise SpeechError(f"speech model {model} not found or incomplete: {error}") from None
    audio = read_wav(wav_path)
    if not len(audio):
        return ""
    inputs = extractor(audio, sampling_rate=SAMPLE_RATE_HZ, return_tensors="pt")
    with torch.no_grad():
        logits = network(inputs.input_values).logits
    return tokenizer.decode(torch.argmax(logits, dim=-1)[0], skip_special_tokens=True).strip()
