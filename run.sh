#!/usr/bin/env bash
# vsynth: text-driven visual speech synthesis with dynamic visemes, contextual features and DNNs
# (Thangthai, Milner & Taylor, Interspeech 2016), as a recipe of numbered stages run in order.
set -euo pipefail

log() {
  local fname=${BASH_SOURCE[1]##*/}
  echo -e "$(date '+%Y-%m-%dT%H:%M:%S') (${fname}:${BASH_LINENO[0]}:${FUNCNAME[1]}) $*"
}

stage=0              # first stage to run
stop_stage=100       # last stage to run
nj=$(nproc)          # parallel jobs (cores)
corpus=auto          # grid | synthetic | generic | auto (see local/corpus.sh)
corpus_dir=          # the generic corpus' folder: <id>.mp4 + <id>.txt [+ <id>.TextGrid] (local/generic)
speaker=             # GRID speaker (default s1) or the generic corpus' speaker id (default: its folder's name)
test_list=           # test ids (GRID default: local/grid/test_ids/<speaker>.txt, else a seeded, recorded 50)
dev_list=            # dev ids of a generic corpus (default: --dev-fraction of the utterances)
test_fraction=0.1    # a generic corpus' test share where no --test-list is given
dev_fraction=0.1     # dev share (GRID: of the non-test utterances)
split_seed=0         # seed of the split
landmark_overrides=conf/landmarks  # stage 2: <utt>_<frame>.pts files that replace or add training landmarks
synthetic_num_utts=  # size of the synthetic corpus (default: conf/synthetic.yaml's)
synthetic_seed=      # seed of the synthetic corpus (default: conf/synthetic.yaml's)
synthetic_conf=conf/synthetic.yaml  # generator settings of the synthetic corpus
aam_conf=conf/aam.yaml           # AAM settings (stages 2-3)
dv_conf=conf/dv.yaml             # dynamic viseme settings (stage 4)
dvpred_conf=conf/dvpred.yaml     # the DV predictor (stage 5)
dnn_conf=conf/dnn/default.yaml   # the networks and their training (stage 8)
dnn_num_procs=1      # stage 8: processes per network (>1: data-parallel, torchrun; each job takes that many cores)
dnn_systems="A B C D E DV PHDV D_stream"  # feature systems of the DNNs (conf/features/<system>.yaml; D is the
                     # seed's PH; D_stream its streaming variant, 160 ms of look-ahead, issue 43)
seq_confs=conf/dnn/blstm_mge.yaml  # stage 8: sequence models (conf/dnn/*.yaml with a model: key; docs/fidelity.md)
seq_systems="D"      # the feature systems each is trained on (DV systems on predicted DVs only; "D PHDV" adds
                     # PH+DV on predicted DVs, below PH on dev: about 1.5 min more, docs/speed.md)
acoustic_confs="conf/acoustic/blstm.yaml conf/acoustic/live.yaml"  # stage 8: acoustic models, the sound to
                     # the face with no phones (issue 45; "" for none); stage 11 animates the test audio
acoustic_voices=true  # stage 11: the acoustic models on other voices (eSpeak NG, shifted audio; local/acoustic_voices.sh)
hsmm_conf=conf/hsmm.yaml         # the HSMM baseline (stages 8-9)
dominance_conf=conf/dominance.yaml  # the dominance model (stages 8-9)
mlpg_gv=false        # stage 9: MLPG with global variance (Toda & Tokuda 2007) for the DNNs
gv_weight=1          # its GV weight (HTS's default)
g2p_conf=conf/g2p.yaml           # the letter-to-sound model (stage 10)
duration_conf=conf/duration.yaml # the phone duration model (stage 10)
asr_modes=           # recognition modes of stage 11 (default: every mode of local/<corpus>/asr_modes)
curve_fps=30         # stage 13: frame rate of the exported animation curves (24, 25, 30, 60...)
face_motion=true     # stage 13's videos with the speaker's head motion and blinks (stage 2's model); false: a still head
abtest_systems="PHDV_matched HSMM"  # stage 14's A/B test (the seed's: DNN PH+DV against the HMM)
mos_systems="PHDV_matched HSMM"     # stage 14's MOS test with hidden reference (ITU-T P.910 ACR-HR)
intel_systems="PHDV_matched HSMM"   # stage 14's speech-in-noise intelligibility test (GRID's keywords)
intel_sentences=24   # its sentences (each viewer sees each once; 12 cells of 4 conditions x 3 SNRs)
viewing_tests="ab mos intelligibility"  # the viewing tests stage 14 packages
package_dir=exp/package  # stage 15: the model package (vsynth say/serve --model, vsynth.api)
package_licence=     # stage 15: the data's licence in the package (default: the corpus recipe's)

help_message=$(cat <<EOM
Usage: $0 [options]
Options (defaults as set now):
  --stage <n>           first stage to run ($stage)
  --stop-stage <n>      last stage to run ($stop_stage)
  --nj <n>              parallel jobs ($nj: the cores)
  --corpus <name>       grid | synthetic | generic | auto ($corpus): auto uses --corpus-dir where given,
                        else GRID (\$GRID, db.sh), else (neither GRID nor --speaker set) the synthetic corpus
  --corpus-dir <dir>    a corpus in the generic layout: <id>.mp4 + <id>.txt [+ <id>.TextGrid]
  --speaker <id>        GRID speaker (s1, s2, ...) or the generic corpus' speaker id (default: its folder)
  --test-list <file>    test ids (GRID: local/grid/test_ids/<speaker>.txt, else a seeded 50, recorded)
  --dev-list <file>     dev ids of a generic corpus
  --test-fraction <f>   test share of a generic corpus without --test-list ($test_fraction)
  --dev-fraction <f>    dev share ($dev_fraction)
  --split-seed <n>      seed of the split ($split_seed)
  --landmark-overrides <dir>  stage 2: <utt>_<frame>.pts files that replace or add training landmarks
                        ($landmark_overrides, where it exists); see docs/porting.md
  --synthetic-num-utts <n>, --synthetic-seed <n>, --synthetic-conf <file> ($synthetic_conf)
                        size, seed and settings of the synthetic corpus (default: the config's)
  --aam-conf <file>     AAM settings ($aam_conf)
  --dv-conf <file>      dynamic viseme settings ($dv_conf)
  --dvpred-conf <file>  the DV predictor ($dvpred_conf)
  --dnn-conf <file>     the networks ($dnn_conf); another file trains into exp/dnn_<system>_<its name>
  --dnn-num-procs <n>   processes per network ($dnn_num_procs); more than 1 trains each data-parallel (torchrun)
  --dnn-systems <list>  the DNNs' feature systems ($dnn_systems); those with DV inputs are
                        also trained and tested on predicted DVs
  --seq-confs <list>    sequence models beside the DNNs ($seq_confs; "" for none): each a config
                        of conf/dnn with a model: key (blstm, transformer, window, ffn_mge...); lists
                        split as the shell splits words: quote an item with a space ("'my confs/a.yaml' b.yaml")
  --seq-systems <list>  the feature systems each sequence model is trained on ($seq_systems)
  --acoustic-confs <list>  acoustic models ($acoustic_confs; "" for none): the speaker's
                        mouth from the sound itself (conf/acoustic/*.yaml; docs/acoustic.md)
  --acoustic-voices true|false  stage 11: score them on voices not the speaker's ($acoustic_voices)
  --hsmm-conf <file>    the HSMM baseline ($hsmm_conf)
  --dominance-conf <file>  the Cohen-Massaro dominance model ($dominance_conf)
  --mlpg-gv true|false  MLPG with global variance for the DNNs ($mlpg_gv; docs/fidelity.md)
  --gv-weight <w>       the weight of its GV term ($gv_weight)
  --g2p-conf <file>     the letter-to-sound model ($g2p_conf)
  --duration-conf <file>  the phone duration model ($duration_conf)
  --asr-modes <list>    recognition modes of stage 11 (default: local/<corpus>/asr_modes; GRID: lm grammar
                        words allphone, others: lm allphone)
  --curve-fps <n>       frame rate of the exported animation curves ($curve_fps)
  --face-motion true|false  stage 13's videos with the speaker's own head motion and blinks ($face_motion;
                        the A/B test's stay still: they compare lips)
  --abtest-systems <list>  systems of the A/B test ($abtest_systems), fixed in advance
  --mos-systems <list>  systems of the MOS test with hidden reference ($mos_systems)
  --intel-systems <list>  systems of the speech-in-noise intelligibility test ($intel_systems)
  --intel-sentences <n>  its test sentences ($intel_sentences; 0: all)
  --viewing-tests <list>  the tests stage 14 packages ($viewing_tests; docs/abtest.md)
  --package-dir <dir>   stage 15's model package ($package_dir)
  --package-licence <text>  the data licence its manifest states (default: the corpus recipe's; a generic
                        corpus must give one)
Stages (in the order they run; every system is a row of exp/systems.tsv, the table of syntheses):
  0  data preparation      corpus root (db.sh)                  -> data/{train,dev,test}, data/corpus
  1  phone alignment       data/*/{wav.scp,text}                -> data/*/phones.ctm, exp/align/*
  2  AAM model             data/train/video.scp                 -> exp/aam/{landmarks,model,face_motion}
  3  AAM tracking          data/*/video.scp, exp/aam/model      -> data/*/feats.scp, exp/aam/{track,report}
  4  dynamic visemes       data/*/feats.scp, phones             -> exp/dv, data/*/dv.ctm (oracle DVs)
  5  DV prediction         phone-only labels, data/*/dv.ctm     -> exp/labels_ph/*, exp/dvpred/* (predicted DVs)
  6  contextual labels     phones, words, DVs                   -> exp/labels/* (oracle), exp/labels_dvpred/*
  7  feature archives      labels, data/{train,dev}/feats.scp   -> dump/*, dump_dvpred/* (+ stats.npz),
                           data/{train,dev}/wav.scp             -> dump_acoustic/<key>/* (filterbank, copies)
  8  model training        dump*, exp/labels_ph/train, data/train -> the table's models: exp/dnn_*, exp/hsmm, exp/dominance
  9  synthesis             the models, the test set's inputs    -> each row's synth dir (feats.scp), aligned timings
  10 text only             data/test/text                       -> exp/g2p, exp/duration, exp/tts, synth/test_text*
  11 audio only            data/test/wav.scp                    -> exp/asr/test/<mode>, synth/test_asr_<mode>,
                           (acoustic models: no phones)         -> exp/acoustic_*/synth/test, exp/acoustic_voices
  12 scoring               the syntheses, data/test/feats.scp   -> exp/results/{RESULTS.md,*.json,words.json,figure1.png}, RESULTS.md;
                           no-video networks on data/dev        -> exp/results/dev, exp/default_system (chosen on dev)
  13 rendering, exports    the best no-video system, baselines  -> exp/results/video, exp/{hsmm,dominance}/video, exp/curves,
                           dlib on the renders and the real video -> exp/results/renders/RESULTS.md
  14 viewing tests         the systems named for each test      -> exp/abtest, exp/mos, exp/intelligibility
                                                                   (test.json, stimuli/; served by vsynth.bin.abtest_serve)
  15 model package         the no-video networks and their models -> exp/package (manifest.json; vsynth say,
                                                                   vsynth serve, vsynth.api)
(Stage numbers before this table's release meant other stages; they are not accepted as the old ones.)
EOM
)

log "$0 $*"
. utils/parse_options.sh
if [ $# -ne 0 ]; then
  printf '%s\n' "$help_message" >&2
  exit 1
fi

# One run at a time in a recipe dir: a second ./run.sh refuses, naming the first (exp/.lock).
. utils/lock.sh exp
utils/setup_env.sh
utils/setup_tools.sh   # eSpeak NG, the voice of vsynth say --speak espeak
. ./path.sh
. ./cmd.sh
. ./db.sh

# The lists of config files, split as the shell splits words: quote an item with a space inside the
# list (--seq-confs "'my confs/a.yaml' conf/dnn/b.yaml"); one existing path is that path.
list_items() {
  python3 -c '
import sys
from vsynth.utils.cli import split_list
try:
    print("\n".join(split_list(*sys.argv[2:])))
except ValueError as e:
    sys.exit(f"{sys.argv[1]}: ERROR: {e}")' "$0" "$@"
}
seq_conf_items=$(list_items "$seq_confs" --seq-confs)
acoustic_conf_items=$(list_items "$acoustic_confs" --acoustic-confs)
mapfile -t seq_conf_list < <([ -z "$seq_conf_items" ] || echo "$seq_conf_items")
mapfile -t acoustic_conf_list < <([ -z "$acoustic_conf_items" ] || echo "$acoustic_conf_items")
for c in "${seq_conf_list[@]}"; do [ -f "$c" ] || { echo "$0: ERROR: --seq-confs: '$c' is not a file (quote an item with a space inside the list)" >&2; exit 1; }; done
for c in "${acoustic_conf_list[@]}"; do [ -f "$c" ] || { echo "$0: ERROR: --acoustic-confs: '$c' is not a file (quote an item with a space inside the list)" >&2; exit 1; }; done

corpus=$(local/corpus.sh --speaker "$speaker" --corpus-dir "$corpus_dir" --stage "$stage" "$corpus" data)
log "corpus: $corpus"
# The acoustic models learn from the corpus' audio: none where it has none (the synthetic corpus; a
# generic corpus of silent videos, known once stage 0 has made data/train)
no_audio() {
  if [ -n "$acoustic_confs" ] && { [ "$corpus" = synthetic ] || { [ -d data/train ] && [ ! -f data/train/wav.scp ]; }; }; then
    log "the corpus has no audio: no acoustic models (--acoustic-confs)"
    acoustic_confs='' acoustic_conf_list=()
    return 0
  fi
  return 1
}
no_audio || true
modes=local/$corpus/asr_modes
[ -n "$asr_modes" ] || asr_modes=$(grep -v '^#' "$modes" | cut -d' ' -f1 | xargs)
sets="train dev test"
systems=exp/systems.tsv
# Every settings file given, checked before any work (keys, types, ranges; one line naming file and key).
configs=(aam="$aam_conf" dv="$dv_conf" dvpred="$dvpred_conf" dnn="$dnn_conf" hsmm="$hsmm_conf"
  dominance="$dominance_conf" g2p="$g2p_conf" duration="$duration_conf")
for c in "${seq_conf_list[@]}"; do configs+=(dnn="$c"); done
for c in "${acoustic_conf_list[@]}"; do configs+=(acoustic="$c"); done
python3 -m vsynth.bin.show_config --check "${configs[@]}"

write_table() {
  python3 -m vsynth.bin.systems write --dnn-systems "$dnn_systems" --dnn-conf "$dnn_conf" --hsmm-conf "$hsmm_conf" \
    --dominance-conf "$dominance_conf" --asr-modes "$asr_modes" --seq-confs "$seq_confs" --seq-systems "$seq_systems" \
    --acoustic-confs "$acoustic_confs" "$systems"
}
write_table

if [ "$stage" -le 0 ] && [ "$stop_stage" -ge 0 ]; then
  export VSYNTH_STAGE=0   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 0: data preparation: $corpus -> data/{train,dev,test}"
  local/data_prep.sh --nj "$nj" --cmd "$train_cmd" --speaker "$speaker" --corpus-dir "$corpus_dir" \
    --test-list "$test_list" --dev-list "$dev_list" --test-fraction "$test_fraction" --dev-fraction "$dev_fraction" \
    --split-seed "$split_seed" --synthetic-num-utts "$synthetic_num_utts" \
    --synthetic-seed "$synthetic_seed" --synthetic-conf "$synthetic_conf" "$corpus" data
fi

if no_audio; then write_table; fi   # stage 0 found no audio: the table without the acoustic rows

if [ "$stage" -le 1 ] && [ "$stop_stage" -ge 1 ]; then
  export VSYNTH_STAGE=1   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 1: phone forced alignment: data/{train,dev,test}/{wav.scp,text} -> data/*/phones.ctm"
  for x in $sets; do
    steps/align_phones.sh --nj "$nj" --cmd "$train_cmd" "data/$x" "exp/align/$x"
  done
fi

if [ "$stage" -le 2 ] && [ "$stop_stage" -ge 2 ]; then
  export VSYNTH_STAGE=2   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 2: AAM landmark bootstrap and model: data/train/video.scp -> exp/aam/model"
  overrides=$landmark_overrides   # the default, conf/landmarks, only where the recipe dir has one
  [ "$overrides" = conf/landmarks ] && [ ! -d conf/landmarks ] && overrides=
  steps/aam_build.sh --aam-config "$aam_conf" --annotations "$(local/annotations.sh data)" \
    --overrides "$overrides" data/train exp/aam
  steps/face_motion.sh --nj "$nj" data/train exp/aam/model exp/aam/face_motion
fi

if [ "$stage" -le 3 ] && [ "$stop_stage" -ge 3 ]; then
  export VSYNTH_STAGE=3   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 3: AAM tracking at $(python3 -m vsynth.bin.show_config "$aam_conf" | sed -n 's/^frame_rate: *//p') fps: data/{train,dev,test}/video.scp -> data/*/feats.scp, exp/aam/track/*"
  for x in $sets; do
    steps/aam_track.sh --nj "$nj" --cmd "$train_cmd" --aam-config "$aam_conf" "data/$x" exp/aam/model "exp/aam/track/$x"
  done
  steps/aam_report.sh data/test exp/aam/model exp/aam/track/test exp/aam/report/test
fi

if [ "$stage" -le 4 ] && [ "$stop_stage" -ge 4 ]; then
  export VSYNTH_STAGE=4   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 4: dynamic visemes: data/train/feats.scp -> exp/dv, data/{train,dev,test}/dv.ctm"
  steps/dv_train.sh --nj "$nj" --dv-config "$dv_conf" data/train exp/dv data/dev data/test
fi

if [ "$stage" -le 5 ] && [ "$stop_stage" -ge 5 ]; then
  export VSYNTH_STAGE=5   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 5: DV prediction from the phones: phone-only labels -> exp/dvpred/{train (jackknife),dev,test}/dv.ctm"
  for x in $sets; do
    steps/make_labels.sh --dv-ctm none "data/$x" "exp/align/$x" "exp/labels_ph/$x"
  done
  steps/train_dv_predictor.sh --nj "$nj" --cmd "$train_cmd" --dvpred-config "$dvpred_conf" \
    exp/labels_ph/train data/train/dv.ctm exp/labels_ph/dev data/dev/dv.ctm exp/dv exp/dvpred
  for x in dev test; do
    steps/predict_dvs.sh "exp/labels_ph/$x" exp/dvpred "exp/dvpred/$x"
  done
  steps/score_dvs.sh exp/dvpred train=data/train/dv.ctm,exp/dvpred/train/dv.ctm,exp/labels_ph/train \
    dev=data/dev/dv.ctm,exp/dvpred/dev/dv.ctm,exp/labels_ph/dev test=data/test/dv.ctm,exp/dvpred/test/dv.ctm,exp/labels_ph/test
  grep "^| test |" exp/dvpred/report.md
fi

if [ "$stage" -le 6 ] && [ "$stop_stage" -ge 6 ]; then
  export VSYNTH_STAGE=6   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 6: contextual labels: data/*/{text,phones.ctm}, words.ctm, DVs -> exp/labels/*, exp/labels_dvpred/*"
  for x in $sets; do
    steps/make_labels.sh "data/$x" "exp/align/$x" "exp/labels/$x"
    steps/make_labels.sh --dv-ctm "exp/dvpred/$x/dv.ctm" "data/$x" "exp/align/$x" "exp/labels_dvpred/$x"
  done
fi

if [ "$stage" -le 7 ] && [ "$stop_stage" -ge 7 ]; then
  export VSYNTH_STAGE=7   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 7: feature archives: labels, data/*/feats.scp -> dump/*, dump_dvpred/* (test: inputs only)"
  for d in dump dump_dvpred; do
    labels=exp/labels
    [ "$d" = dump_dvpred ] && labels=exp/labels_dvpred
    for x in $sets; do
      outputs=true
      [ "$x" = test ] && outputs=false   # synthesis reads the labels alone; scoring reads data/test/feats.scp
      steps/dump_features.sh --outputs "$outputs" "data/$x" "$labels/$x" exp/dv "$d/$x"
    done
    steps/feature_stats.sh "$d/train" exp/dv "$d/stats.npz" "exp/features${d#dump}"
  done
  # the acoustic models' filterbank (one dump per features and augmentation; training copies augmented)
  for c in "${acoustic_conf_list[@]}"; do
    key=$(python3 -m vsynth.bin.acoustic_key "$c")
    steps/dump_acoustic.sh --acoustic-config "$c" --augment true data/train "dump_acoustic/$key/train"
    steps/dump_acoustic.sh --acoustic-config "$c" data/dev "dump_acoustic/$key/dev"
  done
fi

if [ "$stage" -le 8 ] && [ "$stop_stage" -ge 8 ]; then
  export VSYNTH_STAGE=8   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 8: training every model of $systems (DNNs, HSMM, dominance): dump*/ -> exp/dnn_*, exp/hsmm, exp/dominance"
  steps/train_systems.sh --nj "$nj" --cmd "$train_cmd" --num-procs "$dnn_num_procs" \
    "$systems" data/train exp/labels_ph/train exp/dv
fi

if [ "$stage" -le 9 ] && [ "$stop_stage" -ge 9 ]; then
  export VSYNTH_STAGE=9   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 9: synthesis of the test set on its aligned phone timings by every system of $systems"
  steps/synth_systems.sh --nj "$nj" --cmd "$decode_cmd" --gv "$mlpg_gv" --gv-weight "$gv_weight" "$systems" data/test
fi

if [ "$stage" -le 10 ] && [ "$stop_stage" -ge 10 ]; then
  export VSYNTH_STAGE=10   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 10: text-only synthesis of the test set: data/test/text -> exp/tts/test, exp/dnn_*/synth/test_text*"
  local/run_text.sh --nj "$nj" --cmd "$train_cmd" --g2p-conf "$g2p_conf" --duration-conf "$duration_conf" \
    --gv "$mlpg_gv" --gv-weight "$gv_weight" "$systems" data/test exp/tts/test
fi

if [ "$stage" -le 11 ] && [ "$stop_stage" -ge 11 ]; then
  export VSYNTH_STAGE=11   # recorded in each marker of the stage (a refusal names the stage to rerun)
  if [ -f data/test/wav.scp ]; then
    log "Stage 11: audio-only lip sync of the test set ($asr_modes): data/test/wav.scp -> exp/asr/test"
    local/run_asr.sh --nj "$nj" --cmd "$decode_cmd" --gv "$mlpg_gv" --gv-weight "$gv_weight" \
      "$systems" "$modes" data/test exp/asr/test
    # the acoustic models: the sound itself, no phones; then on voices not the speaker's
    mapfile -t acoustic < <(python3 -m vsynth.bin.systems select --family acoustic --columns model_dir,synth_dir "$systems")
    for row in "${acoustic[@]}"; do
      [ -n "$row" ] || continue
      IFS=$'\t' read -r model out <<< "$row"
      steps/synth_acoustic.sh "$model" data/test "$out"
    done
    if [ "$acoustic_voices" = true ] && [ -n "${acoustic[*]}" ]; then
      local/acoustic_voices.sh --nj "$nj" "$systems" data/test exp/acoustic_voices
    fi
  else
    log "Stage 11: skipped: the test set has no audio (data/test/wav.scp)"
  fi
fi

if [ "$stage" -le 12 ] && [ "$stop_stage" -ge 12 ]; then
  export VSYNTH_STAGE=12   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 12: scoring: the syntheses vs data/test/feats.scp -> exp/results/{RESULTS.md,*.json,figure1.png}"
  # the default of local/animate.sh and local/lipsync.sh: the no-video network best on dev, never on test
  steps/choose_system.sh --gv "$mlpg_gv" --gv-weight "$gv_weight" "$systems" data/dev exp/results/dev
  # the default of local/lipsync.sh without a transcript: an acoustic model, or recognition (on dev)
  steps/choose_lipsync.sh --nj "$nj" --cmd "$decode_cmd" "$systems" data/dev exp/results/dev_lipsync
  word_classes=local/$corpus/word_classes.txt   # the word classifier's classes, where the corpus names them
  [ -f "$word_classes" ] || word_classes=
  steps/score.sh --systems "$systems" --figure-systems B,C,PHDV_matched,HSMM,Dominance --aam-dir exp/aam/model \
    --asr-dir exp/asr/test --corpus "$corpus" --dnn-conf "$dnn_conf" --gv "$mlpg_gv" --gv-weight "$gv_weight" \
    --word-train data/train --word-dev data/dev --word-classes "$word_classes" --voices exp/acoustic_voices/voices.json \
    data/test exp/results
  cp exp/results/RESULTS.md RESULTS.md
fi

if [ "$stage" -le 13 ] && [ "$stop_stage" -ge 13 ]; then
  export VSYNTH_STAGE=13   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 13: rendering the best no-video system and the baselines; animation curves -> exp/results/video, exp/curves"
  mapfile -t no_video < <(python3 -m vsynth.bin.systems select --family dnn --timing aligned --dvs "- pred matched" \
    --done true --scp "$systems")
  motion=()
  if [ "$face_motion" = true ] && [ -f exp/aam/face_motion/face_motion.json ]; then
    motion=(--face-motion exp/aam/face_motion/face_motion.json)
  elif [ "$face_motion" = true ]; then
    log "no head motion or blinks: exp/aam/face_motion/face_motion.json is missing (stage 2 learns it); still heads"
  fi
  steps/render_best.sh --nj "$nj" "${motion[@]}" data/test exp/aam/model exp/results "${no_video[@]}"
  local/run_exports.sh --nj "$nj" "${motion[@]}" --curve-fps "$curve_fps" "$systems" data/test data/train exp/aam/model exp/curves
  # What dlib sees on the renders (src/vsynth/scoring/renders.py): the best system and the baselines
  # against the real videos, beside the rendered reconstruction of the real track (the renderer's ceiling)
  steps/render.sh --nj "$nj" "${motion[@]}" --caption reconstruction data/test data/test/feats.scp exp/aam/model \
    exp/results/video_reconstruction
  renders=(reconstruction=exp/results/video_reconstruction "$(python3 -m vsynth.bin.best_system exp/results "${no_video[@]%%=*}")=exp/results/video")
  for family in hsmm dominance; do
    mapfile -t baselines < <(python3 -m vsynth.bin.systems select --family "$family" --done true --columns name,model_dir "$systems")
    for row in "${baselines[@]}"; do
      IFS=$'\t' read -r name dir <<< "$row"
      if [ -n "$row" ] && [ -f "$dir/video/.done" ]; then renders+=("$name=$dir/video"); fi
    done
  done
  steps/score_renders.sh --nj "$nj" --ceiling reconstruction data/test exp/results/renders "${renders[@]}"
fi

if [ "$stage" -le 14 ] && [ "$stop_stage" -ge 14 ]; then
  export VSYNTH_STAGE=14   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 14: the viewing tests ($viewing_tests) -> exp/abtest, exp/mos, exp/intelligibility"
  local/run_abtest.sh --nj "$nj" --tests "$viewing_tests" --systems "$abtest_systems" --mos-systems "$mos_systems" \
    --intel-systems "$intel_systems" --intel-sentences "$intel_sentences" "$systems" data/test exp/aam/model exp
fi
if [ "$stage" -le 15 ] && [ "$stop_stage" -ge 15 ]; then
  export VSYNTH_STAGE=15   # recorded in each marker of the stage (a refusal names the stage to rerun)
  log "Stage 15: the model package -> $package_dir"
  steps/export_model.sh --licence "$package_licence" . "$package_dir"
fi
log "Successfully finished. [elapsed=${SECONDS}s]"
