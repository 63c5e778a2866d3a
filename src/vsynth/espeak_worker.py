"""eSpeak NG through its C library (speak_lib.h) by ctypes, one synthesis a process: run by
vsynth.speak.synthesize as ``python -I -S espeak_worker.py`` with a JSON request on stdin
({library, voice, rate, pitch, text}); writes to stdout a 4-byte little-endian length, a JSON header
({rate, events: [[type, text position, sample, phoneme name], ...]}) and the int16 samples. The
standard library only, so that it starts in milliseconds. An error is one line on stderr, exit 2.

Synchronous mode: ``espeak_Synth`` calls back with each buffer of audio and its events, each with
the sample at which it falls (WORD: a word of the text starts, at its character position; PHONEME:
a phoneme starts, its IPA name with espeakINITIALIZE_PHONEME_IPA, empty for a pause; END: a clause
ends)."""

import ctypes
import json
import struct
import sys

AUDIO_OUTPUT_SYNCHRONOUS, PHONEME_EVENTS, PHONEME_IPA, DONT_EXIT = 2, 0x1, 0x2, 0x8000
RATE, PITCH = 1, 3  # espeak_PARAMETER
POS_CHARACTER, CHARS_UTF8 = 1, 1
EV_PHONEME = 7
PACKAGE = "espeak-ng"


class SpeakError(Exception):
    pass


class Voice(ctypes.Structure):  # espeak_VOICE
    _fields_ = [("name", ctypes.c_char_p), ("languages", ctypes.c_void_p), ("identifier", ctypes.c_char_p),
                ("gender", ctypes.c_ubyte), ("age", ctypes.c_ubyte), ("variant", ctypes.c_ubyte),
                ("xx1", ctypes.c_ubyte), ("score", ctypes.c_int), ("spare", ctypes.c_void_p)]


class ID(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class Event(ctypes.Structure):  # espeak_EVENT
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint), ("text_position", ctypes.c_int),
                ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", ID)]


CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(Event))


def languages(voice: Voice) -> list:
    """The languages of an espeak_VOICE: (priority byte, name, NUL) pairs, ended by a 0 priority."""
    out, p = [], voice.languages
    while p:
        if ctypes.c_ubyte.from_address(p).value == 0:
            break
        name = ctypes.string_at(p + 1)
        out.append(name.decode("ascii", "replace"))
        p += 2 + len(name)
    return out


def set_voice(lib, name: str) -> None:
    """A voice by its name or file (en-us, gmw/en, en-gb-x-rp; a variant after '+': en-us+f3), else
    the first voice of that language (en-gb is the language of the voice file gmw/en)."""
    if lib.espeak_SetVoiceByName(name.encode()) == 0:
        return
    base, plus, variant = name.partition("+")
    voices = lib.espeak_ListVoices(None)
    i = 0
    while voices and voices[i]:
        v = voices[i].contents
        if base.lower() in (lang.lower() for lang in languages(v)) and v.identifier:
            if lib.espeak_SetVoiceByName(f"{v.identifier.decode()}{plus}{variant}".encode()) == 0:
                return
        i += 1
    raise SpeakError(f"eSpeak NG has no voice {name!r} (espeak-ng --voices lists them)")


def synthesize(request: dict) -> tuple:
    name = request["library"]
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        raise SpeakError(f"eSpeak NG is not installed (no library {name}): install Debian's {PACKAGE} package "
                         f"(apt-get install {PACKAGE}; utils/setup_tools.sh does it)") from None
    lib.espeak_Initialize.restype = ctypes.c_int
    lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int, ctypes.c_uint,
                                 ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
    lib.espeak_ListVoices.restype = ctypes.POINTER(ctypes.POINTER(Voice))
    rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, None, PHONEME_EVENTS | PHONEME_IPA | DONT_EXIT)
    if rate <= 0:
        raise SpeakError(f"eSpeak NG ({name}) could not start (its data missing? reinstall {PACKAGE})")
    chunks, events = [], []

    def callback(wav, n, ev):
        if n > 0:
            chunks.append(ctypes.string_at(wav, 2 * n))
        i = 0
        while ev[i].type != 0:
            e = ev[i]
            phoneme = bytes(e.id.string).split(b"\0")[0].decode("utf-8", "replace") if e.type == EV_PHONEME else ""
            events.append([e.type, e.text_position, e.sample, phoneme])
            i += 1
        return 0

    cb = CALLBACK(callback)
    lib.espeak_SetSynthCallback(cb)
    set_voice(lib, request["voice"])
    lib.espeak_SetParameter(RATE, int(request["rate"]), 0)
    lib.espeak_SetParameter(PITCH, int(request["pitch"]), 0)
    data = request["text"].encode("utf-8") + b"\0"
    err = lib.espeak_Synth(data, len(data), 0, POS_CHARACTER, 0, CHARS_UTF8, None, None)
    lib.espeak_Synchronize()
    if err != 0:
        raise SpeakError(f"eSpeak NG failed on {request['text']!r} (error {err})")
    return rate, events, b"".join(chunks)


def main() -> int:
    try:
        rate, events, pcm = synthesize(json.loads(sys.stdin.buffer.read()))
    except SpeakError as e:
        print(f"SpeakError: {e}", file=sys.stderr)
        return 2
    head = json.dumps({"rate": rate, "events": events}).encode()
    sys.stdout.buffer.write(struct.pack("<I", len(head)) + head + pcm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
