"""Exports for animation tools (src/vsynth/exports.py) and eSpeak NG's voice (src/vsynth/speak.py):
each format written from an animation of the synthetic face and read back by a strict parser of its
published layout (or its consumer: the Khronos glTF-Validator and Blender, where the setup installed
them), the ARKit map's fit, the OpenXR weights, bad input, and eSpeak's timings."""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from vsynth.bin.export_examples import VALIDATOR  # .tools/node/node_modules/gltf-validator (utils/setup_tools.sh)
from vsynth.data.ctm import Segment
from vsynth.exports import (
    ARKIT_MOUTH,
    FORMATS,
    LIVE_LINK_COLUMNS,
    OPENXR_VISEMES,
    ExportError,
    arkit_points,
    arkit_weights,
    check_fps,
    check_targets,
    export,
    fit_arkit,
    format_of,
    gltf_document,
    make_track,
    mouth_model,
    phone_track,
    timecode,
)
from vsynth.synthetic.articulation import articulate
from vsynth.synthetic.face import landmarks_from_parameters

RATE = 100.0
PHONES = ["p", "aa", "m", "iy", "s", "uw", "f", "eh", "t", "ow", "b", "ae", "n", "w", "l", "ch", "sp"]
# Papagayo-NG's CMU_39 phoneme set (its phonemes/CMU_39.json) and "rest"
CMU_39 = set("AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH UH UW V W Y Z ZH"
             .split())


def _utterance(rng, n_phones: int = 12):
    """Phones (s) and the synthetic face's landmarks (T, 34, 2) at 100 fps articulating them."""
    t, phones = 0.0, [Segment(0.0, 0.2, "sil")]
    t = 0.2
    for _ in range(n_phones):
        d = float(rng.uniform(0.06, 0.18))
        phones.append(Segment(round(t, 2), round(t + d, 2), str(rng.choice(PHONES))))
        t = round(t + d, 2)
    phones.append(Segment(t, round(t + 0.2, 2), "sil"))
    n = int(round(phones[-1].end * RATE))
    params = articulate(phones, (np.arange(n) + 0.5) / RATE)
    return phones, np.stack([landmarks_from_parameters(p) for p in params])


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(0)
    neutral = landmarks_from_parameters(np.zeros(5))
    utts = [_utterance(rng) for _ in range(30)]
    unit = float(np.linalg.norm(neutral[0] - neutral[6]))
    return mouth_model([(pts, ph) for ph, pts in utts], neutral, unit, RATE), utts


def _words(phones):
    words, k = [], 0
    speech = [p for p in phones if p.symbol not in ("sil", "sp")]
    while k < len(speech):
        group = speech[k:k + 3]
        words.append(Segment(group[0].start, group[-1].end, f"w{len(words)}"))
        k += 3
    return words


@pytest.fixture(scope="module")
def track(model):
    mouth, utts = model
    phones, pts = utts[0]
    stream = pts.reshape(len(pts), -1)
    words = _words(phones)
    return make_track("u1", stream, RATE, 60.0, lambda x: np.asarray(x).reshape(len(x), 34, 2), mouth, phones, words,
                      sound_file="/data/ü u1.wav", doc={"schema": {"name": "vsynth.animation", "version": 1}})


def test_arkit_map_gives_the_landmarks_back_from_its_weights(model):
    mouth, utts = model
    err = mouth["arkit"]["error"]
    assert err["held_back_utterances"] == 3
    # the synthetic face moves in 4 parameters, which the 22 shapes span: far below the rest shape's error
    assert err["held_back"]["mean_iod"] < 0.25 * err["held_back"]["rest_shape_iod"]
    pts = np.concatenate([p for _, p in utts[:3]])
    w = arkit_weights(pts, mouth["arkit"])
    assert w.shape == (len(pts), len(ARKIT_MOUTH)) and w.min() >= 0 and w.max() <= 1
    back = arkit_points(w, mouth["arkit"])
    assert np.linalg.norm(back[:, :29] - pts[:, :29], axis=-1).mean() < 0.25 * np.linalg.norm(
        pts[:, :29] - np.asarray(mouth["neutral"])[:29], axis=-1).mean()


def test_arkit_weights_follow_the_jaw_and_the_lips():
    neutral = landmarks_from_parameters(np.zeros(5))
    rng = np.random.default_rng(1)
    params = rng.uniform(-0.5, 1.0, size=(400, 5))
    pts = np.stack([landmarks_from_parameters(p) for p in params])
    unit = float(np.linalg.norm(neutral[0] - neutral[6]))
    model = fit_arkit([pts[:200], pts[200:]] * 5, neutral, unit)
    w = arkit_weights(pts, model)
    col = {n: i for i, n in enumerate(ARKIT_MOUTH)}
    jaw = np.stack([landmarks_from_parameters([0, 0, 0, j, 0]) for j in (0.0, 0.5, 1.0)])
    wj = arkit_weights(jaw, model)[:, col["jawOpen"]]
    assert wj[0] == 0 and wj[0] < wj[1] < wj[2]
    rounded = np.stack([landmarks_from_parameters([a, 0, 1.0, 0, 0]) for a in (0.0, 0.8)])
    wr = arkit_weights(rounded, model)
    assert wr[0, col["mouthPucker"]] > wr[0, col["mouthFunnel"]]  # rounded and shut: a pucker
    assert wr[1, col["mouthFunnel"]] > wr[0, col["mouthFunnel"]]  # rounded and open: a funnel
    assert np.all(w[:, col["mouthClose"]] <= w[:, col["jawOpen"]] + 1e-12)


def test_openxr_weights_are_a_distribution_led_by_the_phone(model, track):
    w = track.openxr
    assert w.shape == (len(track.times), 15)
    assert np.allclose(w.sum(1), 1) and w.min() >= 0
    mid = [0.5 * (p.start + p.end) for p in track.phones if p.symbol in ("p", "b", "m")]
    k = [int(np.argmin(np.abs(track.times - t))) for t in mid]
    assert np.mean(w[k].argmax(1) == OPENXR_VISEMES.index("XR_FACE_TRACKING_VISEME_PP_META")) > 0.5


def test_phone_track_crossfades_at_boundaries():
    phones = [Segment(0.0, 0.1, "sil"), Segment(0.1, 0.3, "p"), Segment(0.3, 0.5, "aa"), Segment(0.5, 0.6, "sil")]
    t = np.array([0.05, 0.2, 0.3, 0.4, 0.7])
    tr = phone_track(t, phones, crossfade=0.04)
    pp, aa = OPENXR_VISEMES.index("XR_FACE_TRACKING_VISEME_PP_META"), OPENXR_VISEMES.index(
        "XR_FACE_TRACKING_VISEME_AA_META")
    assert tr[0, 0] == 1 and tr[1, pp] == 1 and tr[3, aa] == 1 and tr[4, 0] == 1
    assert tr[2, pp] == pytest.approx(0.5) and tr[2, aa] == pytest.approx(0.5)
    assert np.allclose(tr.sum(1), 1)


def test_rhubarb_json_is_laid_out_as_rhubarb_writes_it(track, tmp_path):
    path = export(track, "rhubarb", tmp_path / "a.json")
    text = path.read_text(encoding="ascii")  # Rhubarb escapes every non-ASCII character
    cue = r'    \{ "start": \d+\.\d\d, "end": \d+\.\d\d, "value": "[A-HX]" \}'
    grammar = (r'\{\n  "metadata": \{\n    "soundFile": "(?:[^"\\]|\\.)*",\n    "duration": \d+\.\d\d\n  \},\n'
               r'  "mouthCues": \[\n' + cue + r'(?:,\n' + cue + r')*\n  \]\n\}\n')
    assert re.fullmatch(grammar, text), text[:300]
    doc = json.loads(text)
    assert doc["metadata"]["soundFile"] == "/data/ü u1.wav" and "\\u00fc" in text
    cues = doc["mouthCues"]
    assert cues[0]["start"] == 0 and all(a["end"] == b["start"] for a, b in zip(cues, cues[1:]))
    assert [c["value"] for c in cues] == [c["shape"] for c in track.cues]
    assert doc["metadata"]["duration"] == pytest.approx(track.cues[-1]["end"], abs=0.005)


def test_rhubarb_tsv_and_moho_round_trip(track, tmp_path):
    rows = [line.split("\t") for line in export(track, "rhubarb-tsv", tmp_path / "a.tsv").read_text().splitlines()]
    assert [r[1] for r in rows[:-1]] == [c["shape"] for c in track.cues] and rows[-1][1] == "X"
    assert [float(r[0]) for r in rows[:-1]] == pytest.approx([c["start"] for c in track.cues], abs=0.005)
    lines = export(track, "moho", tmp_path / "a.dat").read_text().splitlines()
    assert lines[0] == "MohoSwitch1"
    frames = []
    for line in lines[1:]:
        m = re.fullmatch(r"(\d+) ([A-HX])", line)
        assert m, line
        frames.append(int(m.group(1)))
    assert frames[0] == 1 and all(a < b for a, b in zip(frames, frames[1:]))
    assert frames[-1] == 1 + int(60 * track.cues[-1]["end"] + 1e-9)  # Rhubarb: 1 + floor(fps t)
    pb = export(track, "moho", tmp_path / "b.dat", preston_blair=True).read_text().splitlines()
    assert {line.split()[1] for line in pb[1:]} <= {"MBP", "etc", "E", "AI", "O", "U", "FV", "L", "rest"}


def _read_papagayo(doc: dict) -> list[tuple[str, int, list[tuple[str, int]]]]:
    """What papagayo-ng's LipsyncDoc.open_json reads of a .pg2, key by key, checked as it would use it."""
    words = []
    for key in ("sound_path", "fps", "sound_duration", "num_voices", "voices"):
        assert key in doc, key
    assert doc["version"] == 2 and doc["phoneme_set"] == "CMU_39" and isinstance(doc["fps"], int)
    assert doc["num_voices"] == len(doc["voices"])
    for voice in doc["voices"]:
        for key in ("name", "text", "num_children", "phrases"):
            assert key in voice
        for phrase in voice["phrases"]:
            assert {"text", "start_frame", "end_frame", "tags", "words"} <= set(phrase)
            for word in phrase["words"]:
                assert {"text", "start_frame", "end_frame", "tags", "phonemes"} <= set(word)
                assert phrase["start_frame"] <= word["start_frame"] <= word["end_frame"] <= phrase["end_frame"]
                ph = [(p["text"], p["frame"]) for p in word["phonemes"]]
                assert all(set(p) >= {"text", "frame", "tags"} for p in word["phonemes"])
                assert all(word["start_frame"] <= f <= word["end_frame"] + 1 for _, f in ph)
                words.append((word["text"], word["start_frame"], ph))
    assert all(f <= doc["sound_duration"] for _, f, _ in words)
    return words


def test_papagayo_project_reads_back(track, tmp_path):
    doc = json.loads(export(track, "papagayo", tmp_path / "a.pg2").read_text())
    words = _read_papagayo(doc)
    assert [w for w, _, _ in words] == [w.symbol for w in track.words]
    assert {p for _, _, ph in words for p, _ in ph} <= CMU_39
    assert words[0][1] == int(round(track.words[0].start * 60))
    with pytest.raises(ExportError, match="whole number of frames"):
        export(make_track("u", track.landmarks.reshape(len(track.landmarks), -1), 60.0, 29.97,
                          lambda x: np.asarray(x).reshape(len(x), 34, 2), track.mouth, track.phones, track.words),
               "papagayo", tmp_path / "b.pg2")


def test_live_link_face_csv(track, tmp_path):
    text = export(track, "arkit", tmp_path / "a.csv").read_text()
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["Timecode", "BlendShapeCount", *LIVE_LINK_COLUMNS] and len(rows[0]) == 63
    assert len(rows) - 1 == len(track.times)
    col = {n: i for i, n in enumerate(rows[0])}
    got = []
    for m, row in enumerate(rows[1:]):
        assert re.fullmatch(r"\d\d:\d\d:\d\d:\d\d\.\d\d\d", row[0]) and row[0] == timecode(m, 60)
        assert row[1] == "61" and len(row) == 63
        values = [float(v) for v in row[2:]]
        assert min(values) >= 0 and max(values) <= 1
        got.append([float(row[col[n[0].upper() + n[1:]]]) for n in ARKIT_MOUTH])
    assert np.allclose(got, track.arkit, atol=1e-7)  # the CSV's weights are the track's
    assert {row[col["EyeBlinkLeft"]] for row in rows[1:]} == {"0"}
    unity = list(csv.reader(io.StringIO(export(track, "arkit", tmp_path / "u.csv", weight_scale=100).read_text())))
    assert float(unity[5][col["JawOpen"]]) == pytest.approx(100 * track.arkit[4, 0], abs=1e-5)


def test_timecode():
    assert timecode(0, 60) == "00:00:00:00.000"
    assert timecode(61, 60) == "00:00:01:01.000"
    assert timecode(60 * 3661 + 59, 60) == "01:01:01:59.000"
    assert timecode(1, 29.97).startswith("00:00:00:01.")


def test_openxr_json_and_csv(track, tmp_path):
    doc = json.loads(export(track, "openxr", tmp_path / "a.json").read_text())
    assert doc["extension"] == "XR_META_face_tracking_visemes" and doc["visemes"] == list(OPENXR_VISEMES)
    w = np.array(doc["weights"])
    assert w.shape == (len(track.times), 15) and np.allclose(w.sum(1), 1, atol=1e-3)
    rows = list(csv.reader(io.StringIO(export(track, "openxr", tmp_path / "a.csv", targets="PP,AA").read_text())))
    assert rows[0] == ["frame", "time", "XR_FACE_TRACKING_VISEME_PP_META", "XR_FACE_TRACKING_VISEME_AA_META"]
    assert len(rows) == len(track.times) + 1


def _glb_parts(data: bytes) -> tuple[dict, bytes]:
    """A strict reading of the GLB container (glTF 2.0, section 4.4): header, JSON chunk, BIN chunk."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and version == 2 and length == len(data)
    n, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A and n % 4 == 0
    doc = json.loads(data[20:20 + n])
    m, kind = struct.unpack_from("<II", data, 20 + n)
    assert kind == 0x004E4942 and m % 4 == 0 and 28 + n + m == len(data)
    return doc, data[28 + n:28 + n + m]


def _accessor(doc: dict, blob: bytes, k: int) -> np.ndarray:
    a = doc["accessors"][k]
    v = doc["bufferViews"][a["bufferView"]]
    dtype = {5126: np.float32, 5123: np.uint16}[a["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3}[a["type"]]
    return np.frombuffer(blob, dtype, a["count"] * width, v["byteOffset"]).reshape(a["count"], width)


def test_gltf_morph_targets_and_animation_round_trip(track, tmp_path):
    doc, blob = _glb_parts(export(track, "gltf", tmp_path / "a.glb").read_bytes())
    mesh = doc["meshes"][0]
    assert mesh["extras"]["targetNames"] == list(ARKIT_MOUTH)
    assert all(len(p["targets"]) == len(ARKIT_MOUTH) for p in mesh["primitives"])
    anim = doc["animations"][0]
    assert anim["channels"][0]["target"] == {"node": 0, "path": "weights"}
    times = _accessor(doc, blob, anim["samplers"][0]["input"])[:, 0]
    weights = _accessor(doc, blob, anim["samplers"][0]["output"]).reshape(len(times), -1)
    assert np.allclose(times, track.times, atol=1e-6) and np.allclose(weights, track.arkit, atol=1e-6)
    # the morph targets are the ARKit map: the mesh at the track's weights is the map's landmarks (m)
    pos = _accessor(doc, blob, mesh["primitives"][0]["attributes"]["POSITION"])
    targets = np.stack([_accessor(doc, blob, t["POSITION"]) for t in mesh["primitives"][0]["targets"]])
    mesh_at = pos[None] + np.einsum("tk,kvc->tvc", weights, targets)
    mapped = arkit_points(track.arkit, track.mouth["arkit"])
    scale = 0.063 / track.mouth["unit_px"]
    origin = np.asarray(track.mouth["neutral"])[29:34].mean(0)
    expect = (mapped - origin) * scale * [1, -1]
    assert np.allclose(mesh_at[..., :2], expect, atol=1e-5)
    sub, _ = gltf_document(track, "jawOpen,mouthFunnel")
    assert sub["meshes"][0]["extras"]["targetNames"] == ["jawOpen", "mouthFunnel"]
    xr, _ = gltf_document(track, "openxr")
    assert xr["meshes"][0]["extras"]["targetNames"] == list(OPENXR_VISEMES)
    embedded = json.loads(export(track, "gltf", tmp_path / "a.gltf").read_text())
    assert embedded["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")


def _validate(path: Path) -> dict:
    """The Khronos glTF-Validator's report on a file (numErrors, numWarnings, messages)."""
    from vsynth.bin.export_examples import validate

    return validate(path)


@pytest.mark.skipif(not shutil.which("node") or not VALIDATOR.is_dir(),
                    reason="the Khronos glTF-Validator is not installed (utils/setup_tools.sh --exports true)")
def test_gltf_validator_passes_every_gltf(track, tmp_path):
    for name, targets in (("a.glb", None), ("a.gltf", None), ("x.glb", "openxr"), ("s.glb", "jawOpen,mouthPucker")):
        issues = _validate(export(track, "gltf", tmp_path / name, targets=targets))
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (name, issues["messages"][:5])
    broken = tmp_path / "broken.glb"
    data = bytearray((tmp_path / "a.glb").read_bytes())
    data[-8:] = b"\xff" * 8  # the validator is not a rubber stamp: a damaged buffer is reported
    broken.write_bytes(bytes(data))
    doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
    doc["accessors"][0]["max"] = [0.0, 0.0, 0.0]  # a POSITION bound that is wrong
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    bin_chunk = bytes(data[20 + struct.unpack_from("<I", data, 12)[0]:])
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + bin_chunk
    broken.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    assert _validate(broken)["numErrors"] > 0


@pytest.mark.skipif(not shutil.which("blender"),
                    reason="Blender is not installed (utils/setup_tools.sh --exports true)")
def test_blender_imports_the_gltf(track, tmp_path):
    from vsynth.bin.export_examples import blender

    got = blender(export(track, "gltf", tmp_path / "a.glb"), tmp_path / "report.json")
    mesh = got["meshes"][0]
    assert mesh["shape_keys"] == list(ARKIT_MOUTH)
    assert mesh["keyframes"] == len(track.times)
    assert mesh["animated_keys"] == sorted(ARKIT_MOUTH)
    assert mesh["keyframe_range"][1] == pytest.approx(track.times[-1] * 24, abs=0.01)  # Blender's 24 fps scene


def test_bad_input(track, tmp_path):
    with pytest.raises(ExportError, match="unknown export format 'fbx'"):
        export(track, "fbx", tmp_path / "a.fbx")
    for fps in (0, -1, 1e6, float("nan")):
        with pytest.raises(ExportError, match="fps must be"):
            check_fps(fps)
    with pytest.raises(ExportError, match="between 24 and 100"):
        check_fps(12, "moho")
    with pytest.raises(ExportError, match="'mouthSmile' is not one of the arkit names"):
        gltf_document(track, "jawOpen,mouthSmile")
    with pytest.raises(ExportError, match="'XX' is not one of the openxr names"):
        check_targets("PP,XX", "openxr")
    with pytest.raises(ExportError, match="empty animation"):
        make_track("e", np.zeros((0, 68)), RATE, 60, lambda x: x, track.mouth, track.phones, track.words)
    empty = make_track("e", np.zeros((3, 68)), RATE, 60, lambda x: np.asarray(x).reshape(len(x), 34, 2), track.mouth,
                       [], [])
    # no phones (an animation from the sound itself, issue 45): the lips' formats export, those of
    # timed words and phonemes refuse, saying which to use
    assert export(empty, "rhubarb", tmp_path / "lips.json").is_file()
    with pytest.raises(ExportError, match="utterance e: papagayo holds timed words and phonemes.*acoustic model"):
        export(empty, "papagayo", tmp_path / "e.pg2")
    with pytest.raises(ExportError, match="give the format"):
        format_of("out.csv")
    assert format_of("a.GLB") == "gltf" and set(FORMATS) >= {"openxr", "arkit", "gltf", "moho", "papagayo"}
    with pytest.raises(ExportError, match="weights are 0-1"):
        export(track, "gltf", tmp_path / "a.glb", weight_scale=100)
    old = make_track("o", track.landmarks.reshape(len(track.landmarks), -1), 60.0, 60.0,
                     lambda x: np.asarray(x).reshape(len(x), 34, 2),
                     {k: v for k, v in track.mouth.items() if k not in ("arkit", "openxr")}, track.phones, track.words)
    with pytest.raises(ExportError, match="no arkit map"):
        export(old, "arkit", tmp_path / "o.csv")
    assert not list(tmp_path.glob("*.fbx")) and not (tmp_path / "e.json").exists()


# -- eSpeak NG -------------------------------------------------------------------------------------


def _events(words_at: list[tuple[int, int]], phonemes: list[tuple[int, str]], end: int):
    """Events as the callback collects them: (type, text position, sample, name)."""
    ev = [(1, pos, s, "") for pos, s in words_at] + [(7, 0, s, n) for s, n in phonemes]
    ev.sort(key=lambda e: (e[2], e[0] != 1))
    return ev + [(5, 0, end, "")]


def test_espeak_timings_from_events():
    from vsynth.speak import EVENT_LAG_S, espeak_text, timings

    text, starts = espeak_text(["on", "the", "bed"], {1: "minor"})
    assert text == "on the, bed." and starts == [1, 4, 9]
    r = 1000  # samples a second: easy numbers
    # eSpeak joins "on the" (one WORD event), pauses at the comma, and puts "bed" one character early
    ev = _events([(1, 100), (8, 520)], [(100, "ɔ"), (200, "n"), (300, "ð"), (380, "ə"), (450, ""), (520, "b"),
                                        (600, "ɛ"), (750, "d")], 900)
    phones, words = timings(ev, 1000, r, starts, ["on", "the", "bed"], [2, 2, 3])
    assert [p.symbol for p in phones] == ["sil", "ao", "n", "dh", "ah", "sp", "b", "eh", "d", "sil"]
    assert phones[1].start == pytest.approx(0.1 - EVENT_LAG_S, abs=0.006)
    assert [w.symbol for w in words] == ["on", "the", "bed"]
    assert words[0].end == words[1].start  # "on the" shared out by its pronunciations' lengths
    assert all(a.end == b.start for a, b in zip(phones, phones[1:]))
    # a diphthong with its r is two phones that share its time
    ev = _events([(1, 0)], [(0, "k"), (100, "ɑːɹ")], 400)
    phones, _ = timings(ev, 400, r, [1], ["car"])
    assert [p.symbol for p in phones] == ["k", "aa", "r", "sil"]


def test_espeak_missing_names_the_package(monkeypatch):
    import vsynth.speak as speak

    monkeypatch.setenv("VSYNTH_ESPEAK_LIBRARY", "/nonexistent/libespeak-ng.so.1")
    with pytest.raises(speak.SpeakError, match="install Debian's espeak-ng package"):
        speak.speak(["hello"])


def test_espeak_voice_checks():
    from vsynth.speak import SpeakError, Voice, arpabet

    for bad in (Voice("en us"), Voice(rate=20), Voice(pitch=120)):
        with pytest.raises(SpeakError):
            bad.check()
    assert arpabet("ˈaɪ") == ("ay",)
    with pytest.raises(SpeakError, match="no ARPAbet phone"):
        arpabet("ʘ")


def _have_espeak() -> bool:
    import ctypes.util

    return ctypes.util.find_library("espeak-ng") is not None


@pytest.mark.skipif(not _have_espeak(), reason="eSpeak NG is not installed (utils/setup_tools.sh)")
def test_espeak_speaks_with_timings():
    from vsynth.speak import SpeakError, Voice, speak

    words = ["please", "put", "it", "on", "the", "middle", "shelf"]
    sp = speak(words, {2: "minor"}, Voice("en-gb"), [4, 3, 2, 2, 2, 4, 4])
    assert sp.rate == 22050 and sp.samples.dtype == np.int16 and 1.0 < sp.duration < 4.0
    assert [w.symbol for w in sp.words] == ["please", "put", "it", "on", "the", "middle", "shelf"]
    assert sp.phones[0].start == 0 and sp.phones[-1].symbol == "sil"
    assert sp.phones[-1].end == pytest.approx(sp.duration, abs=0.02)
    assert all(a.end == b.start for a, b in zip(sp.phones, sp.phones[1:]))
    assert "sp" in [p.symbol for p in sp.phones]  # the comma's pause
    assert [p.symbol for p in sp.phones if p.start >= sp.words[0].start and p.end <= sp.words[0].end][:2] == ["p", "l"]
    assert np.abs(sp.samples.astype(float)).max() > 1000
    again = speak(words, {2: "minor"}, Voice("en-gb"), [4, 3, 2, 2, 2, 4, 4])
    assert np.array_equal(again.samples, sp.samples) and again.phones == sp.phones  # deterministic
    fast = speak(words, voice=Voice("en-us", rate=300, pitch=80))
    assert fast.duration < 0.8 * sp.duration
    with pytest.raises(SpeakError, match="no voice 'xx-nosuch'"):
        speak(["hi"], voice=Voice("xx-nosuch"))


@pytest.mark.skipif(not _have_espeak(), reason="eSpeak NG is not installed (utils/setup_tools.sh)")
def test_synthetic_speech_aligns_with_wide_beams_only_where_asked():
    from vsynth.align.sphinx import AlignError, PhoneAligner
    from vsynth.media import resample_int16
    from vsynth.speak import speak

    words = "the quick brown fox jumps over the lazy dog".split()
    sp = speak(words)
    audio = resample_int16(sp.samples, sp.rate, 16000)
    with pytest.raises(AlignError, match="found no alignment"):  # pocketsphinx's default beams prune it
        PhoneAligner().align("fox", audio, words)
    al = PhoneAligner(retry_wide=True).align("fox", audio, words)
    assert [w.symbol for w in al.words] == words
    starts = [w.start for w in al.words]
    assert np.abs(np.array(starts) - [w.start for w in sp.words]).mean() < 0.05  # where eSpeak said them
