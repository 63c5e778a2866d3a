"""The Python API of a trained speaker: load a model package once, animate text, timed phones or a
recording in memory, and get the animation's phones, words, visemes, AAM trajectory, landmarks,
mouth curves, frames or mp4.

    from vsynth.api import Synthesizer
    synth = Synthesizer.load("exp/package")          # a package dir or .tar (steps/export_model.sh)
    anim = synth.from_text("Call me at 3 pm.")
    anim.render("call.mp4")                          # H.264, the speaker background's 25 fps
    anim.landmarks(fps=30)                           # (frames, 34, 2) px of the background

One synthesis path: each step here is the recipe's own code, given what the recipe's stages pass
each other as files in memory instead, rounded as those files round it (CTM times to 10 ms, the
archives' float32): the text front end (stage 10's ``steps/text_frontend.sh``), the duration model
(``steps/time_text.sh``), the labels (stage 6, :func:`vsynth.labels.context.build_structure`), the
DV predictor (stage 5), the compact inputs (stage 7, :func:`vsynth.features.frames.compact_features`),
the network and MLPG (stage 9, :mod:`vsynth.dnn.synthesis`) and the renderer over the speaker
background (:func:`vsynth.aam.background.render_stream`). ``tests/test_recipe.py`` checks that a
package's trajectories equal ``local/animate.sh``'s for the same sentence to 1e-5, in a process
with one BLAS thread as the recipe's tools run (importing this module first sets
``OMP_NUM_THREADS=1`` unless it is set): with more threads float32 sums may differ in their last
bits, which can move a predicted DV boundary by a frame where two paths tie.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # noqa: E402  (before numpy: the recipe's tools run one thread)

import json  # noqa: E402
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from vsynth.data.ctm import Segment, as_written, parse_ctm_lines
from vsynth.media import MediaError, resample_int16
from vsynth.package import Package, PackageError, open_package


class InputError(ValueError):
    """Text, phones or audio that cannot be animated; the message names the input."""


def _segments(x, what: str) -> list[Segment]:
    """Segments of ``(start, end, symbol)`` rows, Segment objects, or CTM lines/text of one utterance."""
    if isinstance(x, os.PathLike) or (isinstance(x, str) and "\n" not in x and os.path.isfile(x)):  # a CTM file
        x = Path(x).read_text(encoding="utf-8")
    if isinstance(x, str):
        ctm = parse_ctm_lines(x.splitlines(), what)
        if len(ctm) != 1:
            raise InputError(f"{what}: a CTM of one utterance expected, got {len(ctm)}")
        return next(iter(ctm.values()))
    out = []
    for k, s in enumerate(x):
        if isinstance(s, Segment):
            out.append(s)
            continue
        try:
            start, end, symbol = s
            out.append(Segment(float(start), float(end), str(symbol)))
        except (TypeError, ValueError):
            raise InputError(f"{what}: item {k}: expected (start, end, symbol), got {s!r}") from None
    if not out:
        raise InputError(f"{what}: empty")
    return out


@dataclass
class Animation:
    """One animated utterance. ``aam``: the static AAM trajectory (frames, dim) at ``rate`` fps,
    frame k standing for the time (k + 0.5) / rate; ``phones``, ``words``, ``dvs``: time-marked
    segments (s); ``timing``: where the phone timings came from (``text``: the duration model,
    ``given``, ``audio``: forced alignment)."""

    utt: str
    text: list[str]  # the normalised words
    phones: list[Segment]
    words: list[Segment]
    dvs: list[Segment] | None
    aam: np.ndarray
    rate: float
    system: str
    timing: str
    warnings: list[str] = field(default_factory=list)
    audio: tuple[np.ndarray, int] | None = None  # the recording it was aligned to, or its speech (samples, rate)
    speech: object | None = None  # eSpeak NG's speech it was timed to (vsynth.speak.Speech), for speak()
    _synth: Synthesizer | None = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        return len(self.aam) / self.rate

    def landmarks(self, fps: float | None = None) -> np.ndarray:
        """The 34 landmarks (frames, 34, 2) in pixels of the speaker background, at ``fps``
        (default: the model's rate), resampled as the animation curves are."""
        from vsynth.animation import resample

        frames = self.aam if fps is None else resample(np.asarray(self.aam, float), self.rate, fps)
        return self._synth._to_points(frames)

    def curves(self, fps: float = 30.0, min_cue: float = 0.06) -> dict:
        """The animation-curve document of stage 13's exports (:func:`vsynth.animation.export_utterance`):
        landmarks, lip opening, mouth width, protrusion, jaw opening, Rhubarb-style viseme weights and
        cues, at ``fps``."""
        from vsynth.animation import export_utterance

        s = self._synth
        if s.mouth_shapes is None:
            raise PackageError(f"{s.package.path}: the package has no mouth shapes (curves/mouth_shapes.json)")
        if fps <= 0:
            raise InputError(f"fps must be positive, got {fps}")
        iod, unit = s._unit
        return export_utterance(self.utt, self.aam, self.rate, fps, s._to_points, s._neutral, iod, s.mouth_shapes,
                                min_cue, unit)

    def to_dict(self, fps: float = 30.0, landmarks: bool = True, curves: bool = True, aam: bool = True) -> dict:
        """The animation document (schema ``vsynth.animation`` version 1, docs/exports.md): text,
        phones, words, DVs (times in s), the viseme timings (Rhubarb's cues, OpenXR's visemes of
        the phones), the AAM trajectory at the model's rate (``aam``: what ``vsynth export
        --animation`` reads back), and at ``fps`` the landmarks, curves and viseme weights."""
        from vsynth.exports import SCHEMA

        seg = lambda xs: [{"start": round(s.start, 3), "end": round(s.end, 3), "symbol": s.symbol} for s in xs]  # noqa: E731
        out = {"schema": dict(SCHEMA), "utterance": self.utt, "text": self.text, "system": self.system,
               "timing": self.timing, "words": seg(self.words), "phones": seg(self.phones), "dvs": seg(self.dvs or []),
               "openxr_visemes": self._openxr_segments(), "duration": round(self.duration, 3), "fps": fps,
               "warnings": self.warnings}
        if aam:
            out["rate"] = self.rate
            out["aam"] = np.round(np.asarray(self.aam, float), 4).tolist()
        if curves and self._synth.mouth_shapes is not None:
            doc = self.curves(fps)
            out["curves"] = doc["curves"]
            out["visemes"] = {k: doc["visemes"][k] for k in ("shapes", "shape", "cues")}
            out["visemes"]["weights"] = doc["visemes"]["weights"]
            out["units"] = doc["units"]
            if landmarks:
                out["landmarks"] = doc["landmarks"]
        elif landmarks:
            out["landmarks"] = np.round(self.landmarks(fps), 3).tolist()
        return out

    def _openxr_segments(self) -> list[dict]:
        """The phones as OpenXR visemes (XrFaceTrackingVisemeMETA names), runs of one merged."""
        from vsynth.exports import OPENXR_OF_PHONE, OPENXR_VISEMES

        out: list[dict] = []
        for p in self.phones:
            v = OPENXR_OF_PHONE.get(p.symbol, OPENXR_VISEMES[0])
            if out and out[-1]["symbol"] == v and abs(out[-1]["end"] - p.start) < 1e-6:
                out[-1]["end"] = round(p.end, 3)
            else:
                out.append({"start": round(p.start, 3), "end": round(p.end, 3), "symbol": v})
        return out

    def track(self, fps: float = 60.0, sound_file: str = "", document: bool = False):
        """The animation ready to export at ``fps`` (:class:`vsynth.exports.Track`): landmarks, the
        ARKit and OpenXR weights and Rhubarb's cues, from the package's mouth model (and with
        ``document``, the animation document of :meth:`to_dict`)."""
        from vsynth.exports import ExportError, check_fps, make_track

        mouth = self._synth.mouth_model
        try:
            doc = self.to_dict(check_fps(fps)) if document else None
            return make_track(self.utt, self.aam, self.rate, fps, self._synth._to_points, mouth, self.phones,
                              self.words, self.text, sound_file, doc=doc)
        except ExportError as e:
            raise InputError(str(e)) from None

    def export(self, path: str | os.PathLike, fmt: str | None = None, fps: float = 60.0, sound_file: str = "",
               **options) -> Path:
        """Writes the animation in an animation tool's format (:mod:`vsynth.exports`: openxr, arkit,
        gltf, moho, papagayo, rhubarb, rhubarb-tsv, json), by default the one its suffix names
        (.glb/.gltf: gltf, .dat: moho, .pg2: papagayo, .tsv: rhubarb-tsv); ``options``:
        ``weight_scale`` (100 for Unity), ``targets`` (glTF's morph targets, OpenXR's columns),
        ``preston_blair`` (Moho's shape names)."""
        from vsynth.exports import ExportError, check_format, export, format_of

        try:
            fmt = check_format(fmt or format_of(path))
            return export(self.track(fps, sound_file, fmt == "json"), fmt, path, **options)
        except ExportError as e:
            raise InputError(str(e)) from None

    def frames(self, fps: float | None = None, face_motion: bool = True, block: int = 25) -> Iterator[np.ndarray]:
        """The video's BGR frames one at a time (painted ``block`` at a time), at ``fps`` (default:
        the speaker background's frame rate), with the speaker's head motion and blinks where the
        package has them (drawn from the utterance id, as ``local/animate.sh`` does)."""
        from vsynth.aam.face_motion import warp_frame

        mask = self._motion_mask(face_motion)
        for frame, move in self._frames(fps, face_motion, block):
            yield frame if move is None else warp_frame(frame, move, mask)

    def _motion_mask(self, face_motion: bool) -> np.ndarray | None:
        """The weights of the head's motion over the frame (face_motion.person_mask: the speaker
        moves, the backdrop stays); None where the whole frame moves or the head is still."""
        motion = self._synth._motion if face_motion else None
        if motion is None:
            return None
        from vsynth.aam.face_motion import person_mask

        return person_mask(motion[0], self._synth._renderer[1].shape[:2])

    def _frames(self, fps: float | None, face_motion: bool,
                block: int = 25) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
        """:meth:`frames` before the head's motion: each frame with its blinks, and the 2 x 3 affine
        that moves it (None for a still head)."""
        from vsynth.aam.track import downsample

        s = self._synth
        renderer, background, info = s._renderer
        rate = fps or info["frame_rate"]
        n = max(1, int(round(len(self.aam) / self.rate * rate)))
        c = downsample(self.aam, self.rate, rate, n) if len(self.aam) > 1 else np.repeat(self.aam, n, 0)
        motion = s._motion if face_motion else None
        if motion is not None:
            from vsynth.aam.face_motion import blink_tracks, tracks

            head, closure = tracks(motion[0], n, self.utt)
        pose = np.asarray(info["pose"], float)
        for i in range(0, n, block):
            painted = renderer.paint_frames(c[i : i + block], pose, background)
            if motion is None:
                yield from ((f, None) for f in painted)
            else:
                yield from zip(*blink_tracks(motion[0], painted, head[i : i + block], closure[i : i + block],
                                             motion[1]))

    def render(self, path: str | os.PathLike, fps: float | None = None, audio=None, face_motion: bool = True,
               crf: int = 18, progress: bool = False) -> Path:
        """Writes the mp4 (H.264, fast start) at ``fps``; ``audio``: a file or (samples, rate) to mux
        (default: the recording a ``from_audio`` animation was aligned to); ``progress``: a progress
        bar of the frames on stderr."""
        from vsynth.aam.render import write_video

        rate = fps or self._synth._renderer[2]["frame_rate"]
        samples = None
        if audio is None and self.audio is not None:
            audio = self.audio
        if audio is not None:
            if isinstance(audio, (str, os.PathLike)):
                from vsynth.media import read_audio_native

                samples, sr = read_audio_native(audio)
            else:
                samples, sr = audio
        frames = self._frames(rate, face_motion)
        if progress:
            from tqdm import tqdm

            frames = tqdm(frames, total=max(1, int(round(self.duration * rate))), desc="render", unit="frame")
        frames, moves = zip(*frames)
        # the head's motion moves the encoder's planes (write_video's warps), the speaker only where
        # the model has the speaker's outline: less work than moving each BGR frame (docs/speed.md)
        write_video(path, list(frames), rate, samples, sr if samples is not None else 16000, crf=crf,
                    warps=None if moves[0] is None else np.stack(moves), warp_mask=self._motion_mask(face_motion))
        return Path(path)


class Synthesizer:
    """A trained speaker loaded from its package (:mod:`vsynth.package`): the models once, then any
    number of animations. ``system``: one of the package's systems (default: the one chosen on
    dev, the manifest's ``default_system``)."""

    def __init__(self, package: Package, system: str | None = None):
        from vsynth.dnn.synthesis import load_system
        from vsynth.dv.learn import dv_symbol
        from vsynth.features.frames import uses_dvs

        self.package = package
        m = package.manifest
        self.system = system or package.default_system
        if self.system not in m["systems"]:
            raise PackageError(f"{package.path}: no system {self.system!r} (it has {', '.join(m['systems'])})")
        self.rate = float(m["frame_rate"])
        self.settings = m["frontend"]
        with np.load(package.file("dv/dv_model.npz")) as z:
            num_dvs = len(z["centroids"])
        self.dv_index = {dv_symbol(k): k for k in range(num_dvs)}
        for f in ("best.pt", "stats.npz"):  # checked (a package opened with check="used") before being read
            package.file(f"systems/{self.system}/{f}")
        d = package.file(f"systems/{self.system}/input.json").parent
        self.trained = load_system(d, package.file(f"systems/{self.system}/features.yaml"), num_dvs, self.rate)
        self.uses_dvs = uses_dvs(self.trained.system.groups)
        self.closures = None  # the system's closure filter (vsynth.aam.closures), applied to whole utterances
        if package.has(f"systems/{self.system}/closures.npz"):
            from vsynth.aam.closures import Closures

            self.closures = Closures.load(package.file(f"systems/{self.system}/closures.npz"))
        self.predictor = None
        if self.uses_dvs:
            from vsynth.dv.predict import load_predictor

            self.predictor = load_predictor(package.file("dvpred/predictor.pt"))

    @classmethod
    def from_recipe(cls, recipe: str | os.PathLike, model_dir: str | os.PathLike, **files) -> Synthesizer:
        """The models of a trained recipe dir in place (:func:`vsynth.package.recipe_view`), with the
        network of ``model_dir``: ``local/animate.sh``'s synthesis."""
        from vsynth.package import recipe_view

        return cls(recipe_view(recipe, model_dir, **files))

    @classmethod
    def load(cls, package: str | os.PathLike, system: str | None = None, check: bool | str = True) -> Synthesizer:
        """The package at ``package`` (a dir or .tar), every file checked against its manifest's hash
        (``check="used"``: each file as it is first read; :func:`vsynth.package.open_package`)."""
        return cls(open_package(package, check=check), system)

    # -- the models loaded on first use --------------------------------------------------------------

    @cached_property
    def frontend(self):
        from vsynth.text.frontend import Frontend, Lexicon

        g2p = self.package.file("g2p/g2p.npz") if self.package.has("g2p/g2p.npz") else None
        return Frontend(Lexicon(g2p), self.settings["pause_minor"], self.settings["pause_major"])

    @cached_property
    def _duration(self):
        from vsynth.duration.model import load_duration_model

        path = self.package.file("duration/duration.pt")
        if self.package.has("duration/questions.hed"):
            self.package.file("duration/questions.hed")
        model = load_duration_model(path, path.parent)
        return model, model.featuriser()

    @cached_property
    def _aam(self):
        from vsynth.aam.background import load_background
        from vsynth.aam.model import AAM

        model = AAM.load(self.package.file("aam/aam.npz"))
        self.package.file("aam/background.png")
        background, info = load_background(self.package.file("aam/background.json").parent)
        return model, background, info

    @cached_property
    def _renderer(self):
        from vsynth.aam.background import background_renderer

        model, background, info = self._aam
        return background_renderer(model, background, info), background, info

    @cached_property
    def _motion(self):
        if not self.package.has("aam/face_motion.json"):
            return None
        from vsynth.aam.face_motion import load_model

        if self.package.has("aam/face_motion_shut_eyes.png"):
            self.package.file("aam/face_motion_shut_eyes.png")
        return load_model(self.package.file("aam/face_motion.json"))

    @cached_property
    def mouth_shapes(self) -> dict | None:
        name = "curves/mouth_shapes.json"
        return json.loads(self.package.file(name).read_text()) if self.package.has(name) else None

    @cached_property
    def mouth_model(self) -> dict:
        """The mouth shapes with the rest shape and length unit of the speaker (the exports' model)."""
        shapes = self.mouth_shapes
        if shapes is None:
            raise PackageError(f"{self.package.path}: the package has no mouth shapes (curves/mouth_shapes.json)")
        out = dict(shapes)
        out.setdefault("neutral", self._neutral.tolist())
        out.setdefault("unit_px", self._unit[0])
        return out

    def from_document(self, doc: dict | str | os.PathLike) -> Animation:
        """An animation back from its document (:meth:`Animation.to_dict`, or a .json file of it)."""
        from vsynth.exports import SCHEMA

        where = "the animation document"
        if not isinstance(doc, dict):
            where = str(doc)
            try:
                doc = json.loads(Path(doc).read_text(encoding="utf-8"))
            except (OSError, ValueError) as e:
                raise InputError(f"{where}: {e}") from None
        schema = doc.get("schema") if isinstance(doc, dict) else None
        if not isinstance(schema, dict) or schema.get("name") != SCHEMA["name"]:
            raise InputError(f"{where}: not a vsynth animation document (no schema {SCHEMA['name']!r})")
        if schema.get("version") != SCHEMA["version"]:
            raise InputError(f"{where}: schema version {schema.get('version')}, this vsynth reads {SCHEMA['version']}")
        if "aam" not in doc or "rate" not in doc:
            raise InputError(f"{where}: it holds no AAM trajectory (written with aam=False)")
        aam = np.asarray(doc["aam"], float)
        if aam.ndim != 2 or len(aam) == 0:
            raise InputError(f"{where}: an empty animation (no AAM frames)")
        model, _, _ = self._aam
        dim = model.combined_modes.shape[0]
        if aam.shape[1] != dim:
            raise InputError(f"{where}: {aam.shape[1]} AAM parameters a frame, the package's AAM has {dim}")
        seg = lambda xs: [Segment(float(x["start"]), float(x["end"]), str(x["symbol"])) for x in xs]  # noqa: E731
        try:
            phones, words = seg(doc["phones"]), seg(doc["words"])
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f"{where}: bad phones or words ({e})") from None
        return Animation(str(doc.get("utterance", "doc")), list(doc.get("text") or [w.symbol for w in words]), phones,
                         words, seg(doc.get("dvs") or []) or None, aam, float(doc["rate"]), str(doc.get("system", "")),
                         str(doc.get("timing", "given")), list(doc.get("warnings", [])), _synth=self)

    def _to_points(self, frames: np.ndarray) -> np.ndarray:
        from vsynth.scoring.score import landmarks

        model, _, info = self._aam
        return landmarks(model, np.asarray(frames), np.array(info["pose"]))

    @property
    def _neutral(self) -> np.ndarray:
        return np.asarray(self._aam[2]["shape"], float)

    @property
    def _unit(self) -> tuple[float, str]:
        iod = self._aam[2].get("inter_ocular_px")
        if iod:
            return float(iod), "IOD"
        n = self._neutral
        return float(np.linalg.norm(n[0] - n[6])), "mouth widths at rest (no IOD in background.json)"

    # -- animation -------------------------------------------------------------------------------------

    def from_text(self, text: str, utt: str = "say") -> Animation:
        """Typed text: normalised, pronounced (CMUdict, then letter to sound), phrased at its
        punctuation and timed by the duration model."""
        utt, text_words, phones, words, lexicon, warnings = self._timed_text(text, utt)
        return self._animate(utt, text_words, phones, words, lexicon, "text", warnings)

    def speak(self, text: str, utt: str = "say", voice=None, timing: str = "events") -> Animation:
        """Typed text spoken by eSpeak NG (:mod:`vsynth.speak`; ``voice``: a :class:`vsynth.speak.Voice`,
        its name, rate and pitch) and animated to that audio, which the render muxes. The sentence is
        normalised and phrased by the front end once, and eSpeak reads those words. ``timing``:
        ``events``, the phones and their times as eSpeak made them (its own phoneme events);
        ``align``, the front end's pronunciations force-aligned to eSpeak's audio (stage 1's aligner,
        as :meth:`from_audio`)."""
        from vsynth.labels.context import StressLexicon
        from vsynth.speak import SpeakError, Voice, speak

        if timing not in ("events", "align"):
            raise InputError(f"timing {timing!r}: 'events' (eSpeak's own) or 'align' (forced alignment)")
        if not isinstance(text, str) or not text.strip():
            raise InputError("the text is empty")
        sent, _, _, prons = self._front_end(utt, text)
        voice = voice if isinstance(voice, Voice) else Voice(voice) if voice else Voice()
        try:
            speech = speak(sent.words, sent.breaks, voice, [len(prons[w][0]) for w in sent.words])
        except SpeakError as e:
            raise InputError(str(e)) from None
        audio = (speech.samples, speech.rate)
        if timing == "align":
            anim = self._from_audio(audio, " ".join(sent.words), utt, retry_wide=True)
            anim.timing = f"espeak {voice.name}, aligned"
        else:
            lexicon = StressLexicon({w: p for w, (p, _) in prons.items()})
            anim = self._animate(utt, sent.words, as_written(utt, speech.phones), as_written(utt, speech.words),
                                 lexicon, f"espeak {voice.name}, its events", [])
            anim.audio = audio
        anim.speech = speech
        return anim

    def _timed_text(self, text: str, utt: str):
        """(utt, words of the text, timed phones, timed words, lexicon, warnings) of typed text (stage
        10's front end and duration model)."""
        from vsynth.duration.model import DurationError, label_utterance, time_utterance
        from vsynth.labels.context import LabelError, StressLexicon, build_structure, full_context_labels

        if not isinstance(text, str) or not text.strip():
            raise InputError("the text is empty")
        sent, phones, words, prons = self._front_end(utt, text)
        phones, words = as_written(utt, phones), as_written(utt, words)
        lexicon = StressLexicon({w: p for w, (p, _) in prons.items()})
        model, featuriser = self._duration
        warnings = []
        try:
            st = build_structure(utt, phones, words, sent.words, lexicon, self.settings["pause_threshold"])
            u = label_utterance(utt, full_context_labels(st))
            timed, timed_words, outside, detail = time_utterance(model, u, phones, words, featuriser)
        except (LabelError, DurationError) as e:
            raise InputError(f"sentence {utt}: {e}") from None
        if outside.any():
            from vsynth.features.generalise import clip_warning

            warnings.append(_warning("duration model", clip_warning("duration", utt, int(outside.sum()),
                                                                      len(outside), "phones", detail)))
        return utt, sent.words, as_written(utt, timed), as_written(utt, timed_words), lexicon, warnings

    def stream(self, utt: str = "stream", lexicon: dict[str, list[str]] | None = None) -> Stream:
        """A streaming synthesis (:class:`Stream`) with this synthesizer's system, which must be a
        streaming one (its feature system has a ``lookahead_ms``)."""
        return Stream(self, utt, lexicon)

    def stream_text(self, text: str, utt: str = "say", on_timing=None) -> Iterator[np.ndarray]:
        """Typed text as a stream: timed whole (the duration model reads the sentence), then given
        to a :class:`Stream` one arrival unit (a word with its phones, or a pause) at a time, the
        frames yielded as they come: (k, dim) static AAM vectors, k >= 0. ``on_timing(phones,
        words)``: called with the timed phones and words before the first frames (what a player
        of the sentence's speech, or a caption, needs)."""
        utt, _, phones, words, lexicon, warnings = self._timed_text(text, utt)
        if on_timing is not None:
            on_timing(phones, words)
        st = Stream(self, utt)
        st.lexicon, st.warnings = lexicon, warnings
        for unit_phones, unit_words in arrival_units(phones, words):
            yield st.push(unit_phones, unit_words)
        yield st.finish()

    def _front_end(self, utt: str, text: str):
        """The sentence, its untimed phones and words, and the pronunciations used (stage 10's front end)."""
        from vsynth.text.normalise import TextError

        try:
            sent = self.frontend.sentence(utt, text)
            return (sent, *self.frontend.untimed(sent))
        except TextError as e:
            raise InputError(str(e)) from None

    def from_phones(self, phones, words, text: Iterable[str] | None = None, utt: str = "phones",
                    lexicon: dict[str, list[str]] | None = None) -> Animation:
        """Timed phones and words (lists of ``(start, end, symbol)`` in s, Segments, or the CTM text of
        one utterance, as ``local/animate.sh --timed`` reads): ``sil``/``sp`` and the 41-phone set of
        conf/phones.txt; ``text``: the words (default: the word segments' symbols); ``lexicon``:
        stressed pronunciations of words CMUdict lacks (a front end's lexicon.txt)."""
        from vsynth.labels.context import StressLexicon
        from vsynth.phones import normalise_phone

        phones = as_written(utt, _segments(phones, "phones"))
        words = as_written(utt, _segments(words, "words"))
        try:
            phones = [replace(p, symbol=normalise_phone(p.symbol)) for p in phones]
        except (KeyError, ValueError) as e:
            raise InputError(f"phones: {e}") from None
        text = list(text) if text is not None else [w.symbol for w in words if w.symbol not in ("sil", "sp")]
        return self._animate(utt, text, phones, words, StressLexicon(lexicon), "given", [])

    def from_audio(self, wav, transcript: str | None = None, utt: str = "audio", synthetic: bool = False,
                   mode: str | None = None) -> Animation:
        """A recording (a file, or ``(samples, rate)``) with its transcript: the transcript through the
        front end, the phones force-aligned to the audio (stage 1's pocketsphinx aligner); the
        recording is muxed into the render. Without a transcript, ``mode`` says how (default: the
        package's ``default_lipsync``, chosen on dev by stage 12): ``recognise`` (the phones
        recognised, the general English language model, then the synthesis network), or
        ``acoustic`` / ``acoustic:<name>`` (:meth:`from_sound`: an acoustic model maps the sound
        itself to the face, no phones). ``synthetic``: the audio is a TTS engine's speech of exactly
        the transcript; where the aligner's default search finds no alignment it searches with wide
        beams (which on a recording would force a wrong transcript onto it instead of refusing it)."""
        if transcript is not None and mode not in (None, "align"):
            raise InputError(f"mode {mode!r}: a transcript is force-aligned (mode align); give one or the other")
        if transcript is None:
            mode = mode or self.package.manifest.get("default_lipsync", "recognise")
            if mode.split(":")[0] == "acoustic":
                return self.from_sound(wav, utt, mode.partition(":")[2] or None)
            if mode != "recognise":
                raise InputError(f"mode {mode!r}: one of recognise, acoustic, acoustic:<name> (without a transcript)")
        return self._from_audio(wav, transcript, utt, synthetic)

    @property
    def acoustic_models(self) -> list[str]:
        """The package's acoustic models (``blstm``, ``live``, ...; :mod:`vsynth.acoustic`)."""
        return list(self.package.manifest.get("acoustic", {}))

    def acoustic(self, name: str | None = None, live: bool = False):
        """An acoustic model of the package (:class:`vsynth.acoustic.model.AcousticModel`), loaded
        once: ``name``, else the one stage 12 chose on dev (``live``: the first live one)."""
        from vsynth.acoustic.model import AcousticModel

        names = self.acoustic_models
        if not names:
            raise PackageError(f"{self.package.path}: the package has no acoustic model (stage 8 trains them where the "
                               "corpus has audio: ./run.sh --acoustic-confs)")
        if name is None:
            info = self.package.manifest.get("acoustic", {})
            if live:
                name = next((n for n in names if info[n].get("live")), None)
                if name is None:
                    raise PackageError(f"{self.package.path}: the package has no live acoustic model")
            else:
                chosen = self.package.manifest.get("default_lipsync", "")
                name = chosen.partition(":")[2] if chosen.startswith("acoustic:") else \
                    next((n for n in names if not info[n].get("live")), names[0])
        if name not in names:
            raise InputError(f"no acoustic model {name!r} (the package has {', '.join(names)})")
        cache = self.__dict__.setdefault("_acoustic_cache", {})
        if name not in cache:
            files = [self.package.file(f"acoustic/{name}/{f}") for f in ("acoustic.json", "stats.npz", "best.pt")]
            model = AcousticModel(files[0].parent)
            if abs(model.rate - self.rate) > 1e-6:
                raise PackageError(f"{files[0]}: an acoustic model at {model.rate:g} fps, the package's frame rate "
                                   f"is {self.rate:g}")
            cache[name] = model
        return cache[name]

    def from_sound(self, wav, utt: str = "audio", model: str | None = None) -> Animation:
        """A recording (a file, or ``(samples, rate)``) animated from its sound alone by an acoustic
        model (default: the one chosen on dev): no transcript, no recognition, no phones; the
        animation's ``phones`` and ``words`` are empty and its timing ``sound``. The recording is
        muxed into the render. A silent recording, one longer than the model's ``max_seconds``
        (stream it: :meth:`listen`), or one that cannot be decoded is an InputError naming it."""
        from vsynth.acoustic.features import AudioInputError
        from vsynth.acoustic.model import SAMPLE_RATE, check_duration

        m = self.acoustic(model)
        warnings: list[str] = []
        try:
            if isinstance(wav, (str, os.PathLike)):
                check_duration(wav, m.acoustic)
            samples16, native = self._read_audio(wav, SAMPLE_RATE)
            aam = m.trajectory(samples16, where=f"audio {wav if isinstance(wav, (str, os.PathLike)) else utt}",
                               log=warnings.append)
        except (AudioInputError, MediaError) as e:
            raise InputError(f"audio: {e}") from None
        anim = Animation(utt, [], [], [], None, aam, self.rate, f"acoustic:{m.name}", "sound", warnings, _synth=self)
        anim.audio = native
        return anim

    def listen(self, model: str | None = None):
        """The live acoustic model on a stream (:class:`vsynth.acoustic.stream.AcousticStream`):
        ``push(samples16)`` returns the AAM frames decided so far, ``finish()`` the rest; frame t
        comes out once the audio to t plus the model's look-ahead (at most 100 ms) is in.
        ``self.frame(aam_row)`` or :meth:`_to_points` turn them into landmarks."""
        from vsynth.acoustic.stream import AcousticStream

        return AcousticStream(self.acoustic(model, live=model is None))

    @staticmethod
    def _read_audio(wav, rate: int):
        """(samples at ``rate``, the recording as it is) of a file or ``(samples, rate)``."""
        from vsynth.media import read_audio, read_audio_native

        if isinstance(wav, (str, os.PathLike)):
            return read_audio(wav, rate), read_audio_native(wav)
        samples, sr = wav
        return resample_int16(np.asarray(samples), int(sr), rate), (np.asarray(samples), int(sr))

    def _from_audio(self, wav, transcript: str | None, utt: str, retry_wide: bool = False) -> Animation:
        from vsynth.align.sphinx import SAMPLE_RATE, AlignError, PhoneAligner
        from vsynth.labels.context import StressLexicon


        try:
            samples16, native = self._read_audio(wav, SAMPLE_RATE)
        except MediaError as e:
            raise InputError(f"audio: {e}") from None
        if len(samples16) < SAMPLE_RATE // 10:
            raise InputError(f"audio: {len(samples16) / SAMPLE_RATE:.2f} s of audio, too short to animate")
        if transcript is None:
            return self._recognised(utt, samples16, native)
        if not transcript.strip():
            raise InputError("the transcript is empty")
        sent, _, _, prons = self._front_end(utt, transcript)
        extra = {w: p for w, (p, _) in prons.items()}
        try:
            alignment = PhoneAligner(extra, retry_wide).align(utt, samples16, sent.words)
        except AlignError as e:
            raise InputError(f"audio: {e}") from None
        anim = self._animate(utt, sent.words, as_written(utt, alignment.phones), as_written(utt, alignment.words),
                             StressLexicon(extra), "audio", [])
        anim.audio = native
        return anim

    def _recognised(self, utt: str, samples16: np.ndarray, native) -> Animation:
        from vsynth.align.recognise import RecogniseError, Recogniser
        from vsynth.labels.context import StressLexicon

        try:
            rec = Recogniser("lm").recognise(utt, samples16)
        except RecogniseError as e:
            raise InputError(f"audio: {e}") from None
        words = [w for w in rec.words if w.symbol not in ("sil", "sp")]
        anim = self._animate(utt, [w.symbol for w in words], as_written(utt, rec.phones), as_written(utt, rec.words),
                             StressLexicon(), "recognised", [])
        anim.audio = native
        return anim

    def _animate(self, utt, text, phones, words, lexicon, timing, warnings) -> Animation:
        """Stages 6 (labels), 5 (DVs predicted from them), 6 again (with the DVs), 7 (inputs), 9."""
        from vsynth.dnn.data import frame_set
        from vsynth.dnn.synthesis import trajectories
        from vsynth.features.dump import StreamLengthError, check_lengths
        from vsynth.features.frames import compact_features
        from vsynth.labels.context import LabelError, build_structure, dv_labels, full_context_labels, parse_labels

        threshold = self.settings["pause_threshold"]
        try:
            st = build_structure(utt, phones, words, text, lexicon, threshold)
            st = parse_labels(utt, full_context_labels(st))  # what stage 6's files hold
            dvs = None
            if self.uses_dvs:
                pred, bad = self.predictor.predict({utt: st})
                if utt not in pred:
                    raise InputError(f"sentence {utt}: no DV path: {bad.get(utt)}")
                dvs = as_written(utt, pred[utt])
                full = build_structure(utt, phones, words, text, lexicon, threshold, dvs)
                st = parse_labels(utt, full_context_labels(full), dv_labels(full))
            num_frames = int(round(st.phones[-1].end * self.rate))
            if num_frames < 1:
                raise InputError(f"sentence {utt}: its phones cover no frame")
            if st.dvs:
                check_lengths(utt, int(round(st.dvs[-1].end * self.rate)), num_frames, 5)
            c = compact_features(st, num_frames, self.dv_index, self.rate)
        except (LabelError, StreamLengthError) as e:
            raise InputError(f"sentence {utt}: {e}") from None
        ts = self.trained
        frames = frame_set([(utt, c.ids.astype(np.float32), c.numerics.astype(np.float32), None)], ts.system,
                           ts.num_dvs, ts.stats, ts.window, f"sentence {utt}", ahead=ts.system.input_ahead(ts.rate))
        ts.check(frames, f"sentence {utt}")
        if utt in frames.clipped:
            from vsynth.features.generalise import clip_warning

            warnings.append(_warning("AAM network", clip_warning("dnn_synth", utt, frames.clipped[utt], len(frames),
                                                                  "frames", frames.outside[utt])))
        aam = trajectories(ts, frames)[0][1]
        if self.closures is not None:
            from vsynth.aam.closures import phones_from_compact

            aam = self.closures.apply(aam, phones_from_compact(c.ids, c.numerics, self.rate), self.rate)
        return Animation(utt, list(text), phones, words, dvs, aam, self.rate, self.system, timing, warnings,
                         _synth=self)


class Stream:
    """Streaming synthesis with bounded look-ahead. The input comes as *arrival units* in time
    order, each whole when it comes: a word with its timed phones, or a phone outside words (a
    pause); :meth:`push` takes the next units and returns the static AAM frames (k, dim) that are
    now final, :meth:`finish` ends the utterance and returns the rest. Frame t is given out once
    the units up to t + the system's look-ahead have come (the network's inputs of frames up to
    t + the MLPG's share are then fixed, :func:`vsynth.features.frames.bound_lookahead`, and the
    sliding-window MLPG needs no more, :class:`vsynth.mlpg.StreamingMLPG`), so the frames a stream
    gives equal the offline synthesis of the same system on the whole utterance
    (``Synthesizer.from_phones``; stage 9 scores that).

    Every push rebuilds the labels and inputs of the utterance so far (the recipe's own path, stages
    6 and 7) and runs the network on the frames that became ready."""

    def __init__(self, synth: Synthesizer, utt: str = "stream", lexicon: dict[str, list[str]] | None = None):
        from vsynth.labels.context import StressLexicon
        from vsynth.mlpg import StreamingMLPG

        ts = synth.trained
        if not ts.system.streaming:
            raise InputError(f"system {synth.system} is not a streaming system (its feature system has no "
                             "lookahead_ms); load a package's streaming system, e.g. D_stream")
        self.synth, self.utt = synth, utt
        self.lexicon = StressLexicon(lexicon)
        self.rate = ts.rate
        self.input_ahead = ts.system.input_ahead(ts.rate)
        self.lookahead_ms = ts.system.lookahead_ms
        self.phones: list[Segment] = []
        self.words: list[Segment] = []
        self.done = 0  # frames through the network
        self.final = False
        self._end = 0.0  # where the phones so far end, as given
        self.warnings: list[str] = []
        std = ts.stats["outputs_std"]
        self.mlpg = StreamingMLPG(std**2, **ts.system.mlpg(ts.rate))

    @property
    def emitted(self) -> int:
        return self.mlpg.emitted

    @property
    def end(self) -> float:
        return self.phones[-1].end if self.phones else 0.0

    def push(self, phones, words=(), final: bool = False) -> np.ndarray:
        """The next arrival units: ``phones`` and ``words`` as ``(start, end, symbol)`` rows (s) or
        Segments, continuing where the last push ended (the first phone at 0); every word whole
        (all its phones in this push or before), every phone inside a word or a pause. Returns the
        frames (k, dim) that became final, as float32."""
        from vsynth.labels.context import NON_SPEECH
        from vsynth.phones import normalise_phone

        if self.final:
            raise InputError(f"stream {self.utt}: the utterance has ended; start a new stream")
        phones = list(phones)
        words = list(words)
        new_p = [] if not phones else _segments(phones, "phones")
        new_w = [] if not words else _segments(words, "words")
        try:
            new_p = [replace(p, symbol=normalise_phone(p.symbol)) for p in new_p]
        except (KeyError, ValueError) as e:
            raise InputError(f"stream {self.utt}: phones: {e}") from None
        t = self._end
        for p in new_p:
            if abs(p.start - t) > 1e-6:
                what = "overlaps the phone before" if p.start < t else "leaves a gap after the phone before"
                raise InputError(f"stream {self.utt}: phone '{p.symbol}' at {p.start:.3f}-{p.end:.3f} s {what} "
                                 f"(which ends at {t:.3f} s): phones come in time order, each where the last ended")
            if p.end <= p.start:
                raise InputError(f"stream {self.utt}: phone '{p.symbol}' at {p.start:.3f} s has no duration")
            t = p.end
        last = self.words[-1].end if self.words else 0.0
        for w in new_w:
            if w.start < last - 1e-6 or w.end <= w.start:
                raise InputError(f"stream {self.utt}: word '{w.symbol}' at {w.start:.3f}-{w.end:.3f} s is out of "
                                 f"order or overlaps the word before (which ends at {last:.3f} s)")
            if w.end > t + 1e-6:
                raise InputError(f"stream {self.utt}: word '{w.symbol}' ends at {w.end:.3f} s, past its phones "
                                 f"({t:.3f} s): a word comes whole, with all its phones")
            last = w.end
        phones_all, words_all = self.phones + new_p, self.words + [w for w in new_w if w.symbol not in NON_SPEECH]
        for p in new_p:
            mid = (p.start + p.end) / 2
            if p.symbol not in NON_SPEECH and not any(w.start <= mid < w.end for w in words_all):
                raise InputError(f"stream {self.utt}: phone '{p.symbol}' at {p.start:.3f} s is in no word given: "
                                 "a word comes with its phones, a phone outside words is a pause (sil, sp)")
        self.phones, self.words = as_written(self.utt, phones_all), as_written(self.utt, words_all)
        self.final = final
        self._end = t
        if not self.phones:
            if final:
                raise InputError(f"stream {self.utt}: the utterance ended with no phones")
            return np.zeros((0, self.mlpg.d), np.float32)
        return self._advance()

    def finish(self) -> np.ndarray:
        """Ends the utterance: the frames left."""
        if self.final:
            return np.zeros((0, self.mlpg.d), np.float32)
        if not self.phones:
            raise InputError(f"stream {self.utt}: no phones came")
        return self.push([], [], final=True)

    def _ready(self, num_frames: int) -> int:
        """Frames whose inputs the units so far fix: all at the end, else those before the last
        unit's first frame by more than the look-ahead."""
        from vsynth.labels.context import NON_SPEECH

        if self.final:
            return num_frames
        k = len(self.phones) - 1
        if self.phones[k].symbol not in NON_SPEECH:  # the last unit is a word: its first phone
            w = self.words[-1]
            while k > 0 and self.phones[k - 1].symbol not in NON_SPEECH and self.phones[k - 1].start >= w.start - 1e-6:
                k -= 1
        start = round(self.phones[k].start * 1e7) / 1e7  # on the labels' time grid, as the inputs see it
        first = int(np.searchsorted((np.arange(num_frames + 1) + 0.5) / self.rate, start, side="left"))
        return max(0, first - self.input_ahead)

    def _advance(self) -> np.ndarray:
        from vsynth.dnn.data import frame_set
        from vsynth.features.frames import compact_features
        from vsynth.labels.context import LabelError, build_structure, full_context_labels, parse_labels

        synth, ts, utt = self.synth, self.synth.trained, self.utt
        end = round(self.end * 1e7) / 1e7  # on the labels' time grid (HTK's 100 ns), as the inputs see it
        # the frames whose centres the phones so far cover (at the end: as offline synthesis counts them, below)
        num_frames = int(np.sum((np.arange(int(end * self.rate) + 2) + 0.5) / self.rate < end))
        ready = num_frames if self.final else min(self._ready(num_frames), num_frames)
        out = []
        if self.final or ready > self.done:
            text = [w.symbol for w in self.words]
            try:
                st = build_structure(utt, self.phones, self.words, text, self.lexicon,
                                     synth.settings["pause_threshold"])
                st = parse_labels(utt, full_context_labels(st))
            except LabelError as e:
                raise InputError(f"stream {utt}: {e}") from None
            if self.final:  # the utterance's frames from its labels' end, as stage 7 and Synthesizer._animate
                num_frames = ready = int(round(st.phones[-1].end * self.rate))
            c = compact_features(st, num_frames, synth.dv_index, self.rate, final=self.final)
            frames = frame_set([(utt, c.ids.astype(np.float32), c.numerics.astype(np.float32), None)], ts.system,
                               ts.num_dvs, ts.stats, ts.window, f"stream {utt}", ahead=self.input_ahead)
            pred = ts.model(frames.active[self.done : ready], frames.dense[self.done : ready])
            mean, std = ts.stats["outputs_mean"], ts.stats["outputs_std"]
            out.append(self.mlpg.push(pred * std + mean))
            self.done = ready
            if self.final and utt in frames.clipped:
                from vsynth.features.generalise import clip_warning

                self.warnings.append(_warning("AAM network", clip_warning(
                    "dnn_synth", utt, frames.clipped[utt], len(frames), "frames", frames.outside[utt])))
        if self.final:
            out.append(self.mlpg.finish())
        if not out:
            return np.zeros((0, self.mlpg.d), np.float32)
        return np.vstack(out).astype(np.float32)


def arrival_units(phones: list[Segment], words: list[Segment]) -> list[tuple[list[Segment], list[Segment]]]:
    """An utterance's timed phones and words as a :class:`Stream` takes them: (phones, words) of each
    arrival unit in time order, a word with its phones, or a pause (sil, sp) alone."""
    from vsynth.labels.context import NON_SPEECH

    spoken = iter([w for w in words if w.symbol not in NON_SPEECH])
    units, i = [], 0
    while i < len(phones):
        if phones[i].symbol in NON_SPEECH:
            units.append((phones[i : i + 1], []))
            i += 1
            continue
        w, j = next(spoken), i
        while j < len(phones) and phones[j].symbol not in NON_SPEECH and phones[j].start < w.end - 1e-6:
            j += 1
        units.append((phones[i:j], [w]))
        i = j
    return units


def _warning(model: str, line: str) -> str:
    """A tool's warning line as the API's: '<model>: <what>' (the tool's name and utterance dropped)."""
    what = line.split("WARNING: ", 1)[-1]
    return f"{model}: {what.split(': ', 1)[-1]}"
