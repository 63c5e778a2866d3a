"""The acoustic model (issue 45): features against Kaldi's and a hand computation, augmentation,
the live variant's causality and stream, bad recordings, and the steps end to end on a corpus the
test makes (sounds whose mouth it knows)."""

from __future__ import annotations

import json
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from vsynth.acoustic.augment import Augmentation, apply, copy_rng, draw, warp_targets
from vsynth.acoustic.features import (
    AudioInputError,
    CausalCmvn,
    FbankConfig,
    OnlineFbank,
    deltas,
    fbank,
)
from vsynth.acoustic.model import load_acoustic_config, shifted

TINY = ROOT / "tests/data/acoustic_tiny.yaml"
LIVE = ROOT / "tests/data/acoustic_live_tiny.yaml"
RATE = 16000


# -- features ------------------------------------------------------------------------------------


def test_fbank_equals_kaldi_native_fbank_without_snipped_edges():
    import kaldi_native_fbank as knf

    x = (np.random.default_rng(0).standard_normal(16000 + 123) * 3000).astype(np.float32)
    opts = knf.FbankOptions()
    opts.frame_opts.dither = 0.0
    opts.frame_opts.snip_edges = False
    opts.mel_opts.num_bins = 40
    online = knf.OnlineFbank(opts)
    online.accept_waveform(RATE, x.tolist())
    online.input_finished()
    ref = np.array([online.get_frame(i) for i in range(online.num_frames_ready)])
    ours = fbank(x, FbankConfig())
    assert ours.shape == ref.shape == (101, 40)  # round(16123 / 160)
    assert np.abs(ours - ref).max() < 1e-3


def _mel(f):
    return 1127.0 * np.log(1.0 + f / 700.0)


def _hand_fbank_frame(frame: np.ndarray, num_bins: int = 40, low=20.0, high=8000.0) -> np.ndarray:
    """Kaldi's fbank of one 400-sample frame written out from its definition: DC removed,
    pre-emphasis 0.97, povey window, a direct DFT at the 257 bins of a 512-point FFT, triangles on
    the mel scale between ``low`` and ``high`` (peak 1 at each bin's centre), log."""
    x = frame.astype(np.float64) - frame.mean()
    y = np.empty_like(x)
    y[1:] = x[1:] - 0.97 * x[:-1]
    y[0] = x[0] - 0.97 * x[0]
    n = np.arange(400)
    y *= (0.5 - 0.5 * np.cos(2 * np.pi * n / 399)) ** 0.85
    k = np.arange(257)
    dft = np.exp(-2j * np.pi * np.outer(k, n) / 512) @ y
    power = np.abs(dft) ** 2
    freqs = k * RATE / 512
    edges = np.linspace(_mel(low), _mel(high), num_bins + 2)
    out = np.empty(num_bins)
    for b in range(num_bins):
        left, centre, right = edges[b : b + 3]
        m = _mel(freqs)
        w = np.where((m > left) & (m <= centre), (m - left) / (centre - left),
                     np.where((m > centre) & (m < right), (right - m) / (right - centre), 0.0))
        out[b] = np.log(max((w * power).sum(), np.finfo(np.float32).eps))
    return out


def test_pure_tone_and_chirp_against_hand_computed_energies():
    t = np.arange(RATE) / RATE
    tone = 8000 * np.sin(2 * np.pi * 1000.0 * t)  # 1 kHz: FFT bin 32 exactly
    ours = fbank(tone)
    for k in (10, 50, 90):  # interior frames: the signal under the whole window
        start = 160 * k - 120
        hand = _hand_fbank_frame(tone[start : start + 400])
        loud = hand > hand.max() - 30  # the bins the tone reaches (the rest is leakage at the float floor)
        assert np.abs(ours[k][loud] - hand[loud]).max() < 1e-3, k
        assert int(np.argmax(ours[k])) == int(np.argmax(hand))
    # the tone's bin is the one whose triangle peaks nearest 1 kHz on the mel scale
    edges = np.linspace(_mel(20.0), _mel(8000.0), 42)
    assert int(np.argmax(ours[50])) == int(np.argmin(np.abs(edges[1:-1] - _mel(1000.0))))
    chirp = 8000 * np.sin(2 * np.pi * (200 * t + 0.5 * 3000 * t**2))  # 200 Hz rising to 3.2 kHz in 1 s
    peaks = np.argmax(fbank(chirp)[5:-5], axis=1)
    assert (np.diff(peaks) >= 0).all() and peaks[-1] - peaks[0] > 15


def test_online_fbank_equals_offline_whatever_the_chunks():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(23456) * 2000
    whole = fbank(x)
    online = OnlineFbank()
    parts, i = [], 0
    while i < len(x):
        n = int(rng.integers(1, 900))
        parts.append(online.accept(x[i : i + n]))
        i += n
    parts.append(online.finish())
    assert np.array_equal(np.vstack(parts), whole)
    assert len(online.buf) <= 400 + 900  # one window and a chunk, not the stream


def test_deltas_and_causal_normalisation():
    x = np.arange(20, dtype=np.float32)[:, None] * np.ones((1, 3), np.float32)
    d = deltas(x, 2)
    assert d.shape == (20, 9) and np.allclose(d[5:15, 3:6], 1.0) and np.allclose(d[5:15, 6:], 0.0)
    y = np.random.default_rng(2).standard_normal((50, 4))
    whole = CausalCmvn(np.zeros(4), np.ones(4), 10)(y)
    c = CausalCmvn(np.zeros(4), np.ones(4), 10)
    parts = np.vstack([c(y[:17]), c(y[17:])])
    assert np.allclose(whole, parts)
    later = y.copy()
    later[30:] += 100.0
    assert np.allclose(CausalCmvn(np.zeros(4), np.ones(4), 10)(later)[:30], whole[:30])  # no future read


# -- augmentation --------------------------------------------------------------------------------


def test_augmentation_is_deterministic_given_its_seed():
    acoustic = load_acoustic_config(TINY).acoustic
    draws = [draw(acoustic, "utt1", k) for k in range(1, 30)]
    assert draws == [draw(acoustic, "utt1", k) for k in range(1, 30)]
    assert len(set(draws)) > 20 and draws[0] != draw(acoustic, "utt2", 1)
    assert {a.speed for a in draws} <= {0.9, 1.0, 1.1} and any(a.telephone for a in draws)
    x = np.random.default_rng(3).standard_normal(8000) * 3000
    aug = Augmentation(speed=1.1, shift=1.2, warp=0.95, snr_db=15.0, noise="pink", rt60=0.3, telephone=True)
    a = apply(x, aug, RATE, copy_rng(5, "u", 1))
    b = apply(x, aug, RATE, copy_rng(5, "u", 1))
    assert np.array_equal(a, b) and abs(len(a) - len(x) / (1.1 * 1.2)) <= 2
    assert not np.array_equal(a, apply(x, aug, RATE, copy_rng(6, "u", 1)))
    assert Augmentation.parse(aug.row()) == aug
    y = np.stack([np.arange(100.0), np.arange(100.0) ** 2], 1)
    w = warp_targets(y, 1.25)
    assert len(w) == 80 and abs(w[40, 0] - ((40 + 0.5) * 1.25 - 0.5)) < 1e-4


# -- a corpus whose mouth the test knows ---------------------------------------------------------

VOWELS = {"aa": (750, 1200, 1.0, 0.0), "iy": (300, 2300, 0.35, 0.0), "uw": (330, 850, 0.4, 1.0)}
CONSONANTS = ("b", "m", "s")


def _utterance(rng, frame_rate: float):
    """A made recording: syllables of a consonant (a burst of noise, or a nasal murmur) and a vowel
    (a harmonic source through two formants), pauses between words; its 'AAM track': coefficient 0
    the mouth opening of each vowel (closed at b and m), 1 the rounding, smoothed and anticipating
    the sound by 40 ms; and its phones."""
    from scipy.signal import lfilter

    f0 = rng.uniform(95, 140)
    pieces, phones, t = [np.zeros(int(0.2 * RATE))], [("sil", 0.0, 0.2)], 0.2
    for _ in range(int(rng.integers(3, 6))):
        for _ in range(int(rng.integers(1, 3))):
            c, v = CONSONANTS[int(rng.integers(3))], list(VOWELS)[int(rng.integers(3))]
            dc, dv = rng.uniform(0.05, 0.09), rng.uniform(0.1, 0.22)
            n = int(dc * RATE)
            cons = rng.standard_normal(n) * (1500 if c == "s" else 300)
            if c == "s":
                cons = lfilter([1, -0.95], [1], cons)
            pieces.append(cons)
            phones.append((c, t, t + dc))
            t += dc
            f1, f2, _, _ = VOWELS[v]
            n = int(dv * RATE)
            k = np.arange(n)
            src = np.zeros(n)
            src[(k % int(RATE / f0)) == 0] = 1.0
            y = src
            for f, bw in ((f1, 90.0), (f2, 120.0)):
                r = np.exp(-np.pi * bw / RATE)
                y = lfilter([1.0], [1, -2 * r * np.cos(2 * np.pi * f / RATE), r * r], y)
            pieces.append(6000 * y / (np.abs(y).max() + 1e-9) * np.hanning(n) ** 0.3)
            phones.append((v, t, t + dv))
            t += dv
        gap = rng.uniform(0.05, 0.15)
        pieces.append(np.zeros(int(gap * RATE)))
        phones.append(("sp", t, t + gap))
        t += gap
    pieces.append(np.zeros(int(0.2 * RATE)))
    phones.append(("sil", t, t + 0.2))
    audio = np.concatenate(pieces) + rng.standard_normal(sum(len(p) for p in pieces)) * 20
    n = int(round(len(audio) / RATE * frame_rate))
    track = np.zeros((n, 6))
    times = (np.arange(n) + 0.5) / frame_rate + 0.04  # the mouth leads the sound
    for sym, s, e in phones:
        on = (times >= s) & (times < e)
        if sym in VOWELS:
            track[on, 0], track[on, 1] = VOWELS[sym][2], VOWELS[sym][3]
        elif sym == "s":
            track[on, 0] = 0.15
    kernel = np.hanning(9) / np.hanning(9).sum()
    for j in range(2):
        track[:, j] = np.convolve(track[:, j], kernel, mode="same")
    track[:, 2:] = 0.05 * rng.standard_normal((n, 4)).cumsum(0) / np.sqrt(np.arange(1, n + 1))[:, None]
    return np.clip(audio, -32768, 32767).astype(np.int16), track.astype(np.float32), phones


def _write_wav(path: Path, samples: np.ndarray, rate: int = RATE) -> None:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.asarray(samples, np.int16).tobytes())


def _made_corpus(root: Path, frame_rate: float = 100.0, sizes=(30, 4, 4)) -> dict:
    from vsynth.data.datadir import write_frame_rate
    from vsynth.utils.kaldi_io import write_ark

    rng = np.random.default_rng(7)
    sets = {}
    for x, n in zip(("train", "dev", "test"), sizes):
        d = root / "data" / x
        (d / "my wavs").mkdir(parents=True, exist_ok=True)
        feats, rows, lens, ctm = [], [], [], []
        for i in range(n):
            utt = f"made-{x}{i:02d}"
            audio, track, phones = _utterance(rng, frame_rate)
            _write_wav(d / "my wavs" / f"{utt}.wav", audio)
            rows.append(f"{utt} {d / 'my wavs' / (utt + '.wav')}\n")
            feats.append((utt, track))
            lens.append(f"{utt} {len(track)}\n")
            ctm += [f"{utt} 1 {s:.3f} {e - s:.3f} {sym}\n" for sym, s, e in phones]
        (d / "wav.scp").write_text("".join(rows))
        (d / "utt2num_frames").write_text("".join(lens))
        (d / "phones.ctm").write_text("".join(ctm))
        write_ark(d / "feats", feats)
        write_frame_rate(d, frame_rate)
        sets[x] = dict(feats)
    return sets


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A scratch recipe dir (links to the project's scripts) with the made corpus, and the tiny
    offline and live models trained on it by the recipe's own steps."""
    root = tmp_path_factory.mktemp("acoustic")
    for name in ("steps", "utils", "local", "conf", "path.sh", "cmd.sh"):
        (root / name).symlink_to(ROOT / name)
    refs = _made_corpus(root)
    out = {"root": root, "refs": refs}
    # the live model's config in a folder with a space, based on a file beside it (issue 46: paths
    # with spaces), as the recordings are (data/*/my wavs)
    confs = root / "my confs"
    confs.mkdir()
    (confs / "acoustic_tiny.yaml").write_text(TINY.read_text().replace("base: ../../", f"base: {ROOT}/"))
    (confs / "live tiny.yaml").write_text(LIVE.read_text())
    for conf, name in ((TINY, "blstm"), (confs / "live tiny.yaml", "live")):
        _steps(root, conf, name)
    return out


def _sh(root: Path, *cmd: str, check: bool = True) -> subprocess.CompletedProcess:
    env = {"PATH": f"{ROOT / '.venv/bin'}:/usr/bin:/bin", "HOME": str(root), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(list(cmd), cwd=root, env=env, capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"{cmd}: exit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def _steps(root: Path, conf: Path, name: str) -> None:
    key = _sh(root, sys.executable, "-m", "vsynth.bin.acoustic_key", str(conf)).stdout.strip()
    _sh(root, "steps/dump_acoustic.sh", "--acoustic-config", str(conf), "--augment", "true", "data/train",
        f"dump_acoustic/{key}/train")
    _sh(root, "steps/dump_acoustic.sh", "--acoustic-config", str(conf), "data/dev", f"dump_acoustic/{key}/dev")
    _sh(root, "steps/train_acoustic.sh", str(conf), f"dump_acoustic/{key}", f"exp/acoustic_{name}")
    _sh(root, "steps/synth_acoustic.sh", f"exp/acoustic_{name}", "data/test", f"exp/acoustic_{name}/synth/test")


def _corr(ref: np.ndarray, syn: np.ndarray, k: int = 0) -> float:
    n = min(len(ref), len(syn))
    return float(np.corrcoef(ref[:n, k], syn[:n, k])[0, 1])


def test_steps_learn_the_mouth_from_the_sound_and_rerun_doing_nothing(made):
    from vsynth.utils.kaldi_io import load_scp

    root, refs = made["root"], made["refs"]
    for name, floor in (("blstm", 0.7), ("live", 0.45)):
        syn = load_scp(root / f"exp/acoustic_{name}/synth/test/feats.scp")
        assert sorted(syn) == sorted(refs["test"])
        for utt, traj in syn.items():
            assert traj.shape == refs["test"][utt].shape  # the AAM track's frames, one for one
        opening = np.mean([_corr(refs["test"][u], syn[u]) for u in syn])
        assert opening > floor, (name, opening)
        info = json.loads((root / f"exp/acoustic_{name}/acoustic.json").read_text())
        assert info["train_utts"] == 2 * 30  # each recording and one augmented copy
    assert json.loads((root / "exp/acoustic_live/acoustic.json").read_text())["lookahead_ms"] == 60.0
    key = _sh(root, sys.executable, "-m", "vsynth.bin.acoustic_key", str(TINY)).stdout.strip()
    rows = (root / f"dump_acoustic/{key}/train/augment.tsv").read_text().splitlines()
    assert len(rows) == 60 and "speed=" in rows[1]
    again = _sh(root, "steps/dump_acoustic.sh", "--acoustic-config", str(TINY), "--augment", "true", "data/train",
                f"dump_acoustic/{key}/train")
    assert "nothing to do" in again.stdout
    for step in (("steps/train_acoustic.sh", str(TINY), f"dump_acoustic/{key}", "exp/acoustic_blstm"),
                 ("steps/synth_acoustic.sh", "exp/acoustic_blstm", "data/test", "exp/acoustic_blstm/synth/test")):
        assert "nothing to do" in _sh(root, *step).stdout


def test_a_dump_is_the_same_twice(made, tmp_path):
    root = made["root"]
    for k in (1, 2):
        _sh(root, sys.executable, "-m", "vsynth.bin.acoustic_dump", "--config", str(TINY), "--targets", "--augment",
            "data/dev", str(tmp_path / f"d{k}"))
    for f in ("feats.ark", "targets.ark", "augment.tsv"):
        assert (tmp_path / "d1" / f).read_bytes() == (tmp_path / "d2" / f).read_bytes(), f


def test_live_stream_equals_offline_and_never_reads_past_its_lookahead(made):
    from vsynth.acoustic.model import AcousticModel
    from vsynth.acoustic.stream import AcousticStream, stream_file
    from vsynth.media import read_audio
    from vsynth.utils.fileio import read_dict

    root = made["root"]
    model = AcousticModel(root / "exp/acoustic_live")
    assert model.live and model.acoustic.total_lookahead_ms(model.net_config) <= 100
    wav = sorted(read_dict(root / "data/test/wav.scp").items())[0][1]
    x = read_audio(wav)
    offline = model.trajectory(x)
    streamed = np.vstack([f for _, f in stream_file(model, x, chunk_ms=30)])
    assert streamed.shape == offline.shape and np.abs(streamed - offline).max() < 1e-3
    # frame t is fixed once the audio to t + look-ahead is in: later audio does not change it
    rate, ahead = model.rate, model.acoustic.total_lookahead_ms(model.net_config) / 1000
    t = 0.8
    cut = int((t + 0.5 / rate + ahead) * RATE) + 200 + 1  # + half a 25 ms window: the last frame's samples
    other = x.copy()
    other[cut:] = np.random.default_rng(4).integers(-20000, 20000, len(x) - cut)
    changed = model.trajectory(other)
    upto = int(t * rate)
    assert np.abs(changed[:upto] - offline[:upto]).max() < 1e-4
    assert np.abs(changed - offline).max() > 1e-2  # the change is seen after it
    stream, got = AcousticStream(model), []
    for i in range(0, cut, 480):
        got.append(stream.push(x[i : min(i + 480, cut)]))
    got = np.vstack(got)
    assert len(got) >= upto and np.abs(got[:upto] - offline[:upto]).max() < 1e-3  # out before the rest arrives


def test_causal_input_shift():
    x = np.arange(10.0)[:, None]
    assert shifted(x, 3)[:, 0].tolist() == [3, 4, 5, 6, 7, 8, 9, 9, 9, 9]


# -- bad recordings ------------------------------------------------------------------------------


def test_bad_recordings_are_refused_or_documented(made, tmp_path):
    from vsynth.acoustic.model import AcousticModel, check_recording
    from vsynth.media import MediaError, read_audio

    root = made["root"]
    model = AcousticModel(root / "exp/acoustic_blstm")
    silent = tmp_path / "silent.wav"
    _write_wav(silent, np.zeros(RATE, np.int16))
    with pytest.raises(AudioInputError, match="silent.*no speech"):
        model.trajectory(read_audio(silent), where=str(silent))
    x = read_audio(sorted((root / "data/test/my wavs").glob("*.wav"))[0])
    warnings = []
    clipped = np.clip(x.astype(np.int32) * 20, -32768, 32767).astype(np.int16)
    traj = model.trajectory(clipped, where="clipped.wav", log=warnings.append)
    assert np.isfinite(traj).all() and any("clipped" in w for w in warnings)
    from vsynth.acoustic.voices import telephone

    warnings.clear()
    narrow = telephone(x, RATE)
    assert np.isfinite(model.trajectory(narrow, where="phone.wav", log=warnings.append)).all()
    assert any("4.5 kHz" in w for w in warnings)
    longer = model.acoustic
    facts = check_recording(x, RATE, "x.wav", longer)
    assert facts["seconds"] == len(x) / RATE
    notaudio = tmp_path / "notes.wav"
    notaudio.write_text("this is not audio\n" * 50)
    with pytest.raises(MediaError, match="notes.wav"):
        read_audio(notaudio)


def test_a_two_hour_file_is_refused_before_it_is_decoded(made, tmp_path):
    from vsynth.acoustic.model import AcousticModel, check_duration

    model = AcousticModel(made["root"] / "exp/acoustic_blstm")
    long = tmp_path / "two_hours.wav"
    with wave.open(str(long), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(8000)
        block = (np.random.default_rng(0).standard_normal(8000 * 60) * 1000).astype(np.int16).tobytes()
        for _ in range(120):
            w.writeframes(block)
    with pytest.raises(AudioInputError, match="two_hours.wav: 120.0 minutes.*live"):
        check_duration(long, model.acoustic)


def test_synthesis_keeps_what_was_written_when_it_fails(made, tmp_path):
    root = made["root"]
    out = tmp_path / "out"
    good = _sh(root, sys.executable, "-m", "vsynth.bin.acoustic_synth", "exp/acoustic_blstm", "data/test", str(out))
    assert "4 recordings" in good.stdout
    before = (out / "feats.scp").read_text(), (out / "feats.ark").read_bytes()
    bad = tmp_path / "bad"
    bad.mkdir()
    silent = tmp_path / "s.wav"
    _write_wav(silent, np.zeros(RATE, np.int16))
    (bad / "wav.scp").write_text(f"a {silent}\nb {tmp_path / 'missing.wav'}\n")
    proc = _sh(root, sys.executable, "-m", "vsynth.bin.acoustic_synth", "exp/acoustic_blstm", str(bad), str(out),
               check=False)
    assert proc.returncode == 1 and "skipping a:" in proc.stderr and "missing.wav" in proc.stderr
    assert "fewer than 95%" in proc.stderr
    assert ((out / "feats.scp").read_text(), (out / "feats.ark").read_bytes()) == before


# -- other voices --------------------------------------------------------------------------------


def test_voice_conditions_and_the_opening_onset():
    from vsynth.acoustic.voices import ffmpeg_shift, opening_onsets, parse_conditions
    from vsynth.data.ctm import Segment

    conds = parse_conditions("shift-0.8 espeak-en-us+f3 espeak-en-us-p85 telephone")
    assert [c.name for c in conds][0] == "speaker" and conds[3].pitch == 85 and conds[3].voice == "en-us"
    assert conds[2].voice == "en-us+f3" and not conds[2].same_time_axis and conds[1].factor == 0.8
    with pytest.raises(ValueError, match="unknown voice condition"):
        parse_conditions("whisper")
    t = np.arange(RATE) / RATE
    tone = (8000 * np.sin(2 * np.pi * 200 * t)).astype(np.int16)
    up = ffmpeg_shift(tone, RATE, 1.25)
    assert len(up) == len(tone)
    spec = np.abs(np.fft.rfft(up[2000:14000].astype(float)))
    assert abs(np.argmax(spec) * RATE / 12000 - 250) < 5  # 200 Hz up by 1.25, tempo kept
    # the aperture opens half-way 20 ms before the vowel's start: onset -20 ms
    rate = 100.0
    a = np.full(100, 1.0)
    a[50:] = 10.0
    a[46:50] = [1.0, 3.0, 7.0, 9.0]
    phones = [Segment(0.0, 0.4, "b"), Segment(0.49, 0.8, "aa")]
    (onset,) = opening_onsets(a, np.full(100, 40.0), phones, rate)
    assert abs(onset - ((47 + 0.625 + 0.5) / rate - 0.49)) < 1e-6
