#!/usr/bin/env bash
# vsynth: text-driven visual speech synthesis with dynamic visemes, contextual features and DNNs
# (Thangthai, Milner & Taylor, Interspeech 2016), as a recipe of numbered stages.
set -euo pipefail

log() {
  local fname=${BASH_SOURCE[1]##*/}
  echo -e "$(date '+%Y-%m-%dT%H:%M:%S') (${fname}:${BASH_LINENO[0]}:${FUNCNAME[1]}) $*"
}

stage=0              # first stage to run
stop_stage=100       # last stage to run
nj=4                 # parallel jobs
corpus=auto          # grid | synth | auto (GRID where it can be found, else the synthetic corpus)
speaker=s1           # GRID speaker
synth_num_utts=300   # size of the synthetic corpus
synth_seed=1         # seed of the synthetic corpus
synth_conf=conf/synth.yaml  # generator settings of the synthetic corpus
aam_conf=conf/aam.yaml      # AAM settings (stages 2-3)

help_message=$(cat <<EOM
Usage: $0 [options]
Options (defaults as set now):
  --stage <n>           first stage to run ($stage)
  --stop-stage <n>      last stage to run ($stop_stage)
  --nj <n>              parallel jobs ($nj)
  --corpus <name>       grid | synth | auto ($corpus); auto uses GRID (\$GRID, db.sh) and falls back
                        to the embedded synthetic corpus when GRID can neither be found nor downloaded
  --speaker <id>        GRID speaker ($speaker)
  --synth-num-utts <n>  utterances of the synthetic corpus ($synth_num_utts)
  --synth-seed <n>      seed of the synthetic corpus ($synth_seed)
  --synth-conf <file>   generator settings of the synthetic corpus ($synth_conf)
  --aam-conf <file>     AAM settings ($aam_conf)
Stages:
  0  data preparation        corpus root (db.sh)            -> data/{train,dev,test}/
  1  phone forced alignment  data/*/{wav.scp,text}          -> data/*/phones.ctm, exp/align/*
                             (skipped for corpora that ship phone timings)
  2  AAM landmarks + model   data/train/video.scp           -> exp/aam/{landmarks,model}
  3  AAM tracking, 100 fps   data/*/video.scp, exp/aam      -> data/*/feats.scp, exp/aam/track/*
  4  dynamic visemes         AAM features                   -> exp/dv, data/*/dv.ctm (not yet implemented)
  5  contextual labels       phones, DVs, text              -> label archives       (not yet implemented)
  6  feature dumping         labels, AAM features           -> dump/*               (not yet implemented)
  7  DNN training            dump/                          -> exp/dnn_<config>     (not yet implemented)
  8  HSMM baseline           labels, AAM features           -> exp/hsmm             (not yet implemented)
  9  synthesis (fwd + MLPG)  model, test inputs             -> exp/*/synth          (not yet implemented)
  10 scoring and reports     synth, reference               -> RESULTS.md           (not yet implemented)
  11 rendering               synth, AAM model               -> exp/*/video          (not yet implemented)
EOM
)

log "$0 $*"
. utils/parse_options.sh
if [ $# -ne 0 ]; then
  printf '%s\n' "$help_message" >&2
  exit 1
fi
last_implemented_stage=3

utils/setup_env.sh
. ./path.sh
. ./cmd.sh
. ./db.sh

# Which corpus: the one stage 0 prepared, unless asked otherwise.
if [ "$corpus" = auto ] && [ -f data/corpus ] && [ "$stage" -gt 0 ]; then
  corpus=$(cat data/corpus)
fi
if [ "$corpus" = auto ]; then
  if [ -d "$GRID/video" ] && [ -d "$GRID/align" ]; then
    corpus=grid
  elif mkdir -p exp/log && local/grid/download.sh --speaker "$speaker" --mirror "$GRID_MIRROR" "$GRID" \
       > exp/log/grid_download.log 2>&1; then
    corpus=grid
  else
    log "GRID is not at GRID=$GRID (db.sh) and could not be downloaded (see exp/log/grid_download.log);"
    log "falling back to the embedded synthetic corpus ($synth_num_utts utterances, seed $synth_seed)"
    corpus=synth
  fi
fi
case "$corpus" in
  grid|synth) ;;
  *) log "unknown corpus '$corpus' (expected grid, synth or auto)"; exit 1 ;;
esac
log "corpus: $corpus"
sets="train dev test"

if [ "$stage" -le 0 ] && [ "$stop_stage" -ge 0 ]; then
  log "Stage 0: data preparation: $corpus -> data/{train,dev,test}"
  mkdir -p data
  if [ -f data/corpus ] && [ "$(cat data/corpus)" != "$corpus" ]; then
    log "data/ holds the $(cat data/corpus) corpus; move data/ and exp/ away to prepare $corpus"
    exit 1
  fi
  if [ "$corpus" = grid ]; then
    local/grid/download.sh --speaker "$speaker" --mirror "$GRID_MIRROR" "$GRID"
    local/grid/data_prep.sh --nj "$nj" --cmd "$train_cmd" --speaker "$speaker" "$GRID" data
  else
    local/synth/data_prep.sh --nj "$nj" --cmd "$train_cmd" --num-utts "$synth_num_utts" --seed "$synth_seed" \
      --generator-config "$synth_conf" "$SYNTH_CACHE" data
  fi
  echo "$corpus" > data/corpus
fi

if [ "$stage" -le 1 ] && [ "$stop_stage" -ge 1 ]; then
  log "Stage 1: phone forced alignment: data/{train,dev,test}/{wav.scp,text} -> data/*/phones.ctm"
  for x in $sets; do
    steps/align_phones.sh --nj "$nj" --cmd "$train_cmd" "data/$x" "exp/align/$x"
  done
fi

if [ "$stage" -le 2 ] && [ "$stop_stage" -ge 2 ]; then
  log "Stage 2: AAM landmark bootstrap and model: data/train/video.scp -> exp/aam/model"
  annotations=
  [ -f data/local/synth/corpus_root ] && annotations=$(cat data/local/synth/corpus_root)/pts
  steps/aam_build.sh --aam-config "$aam_conf" --annotations "$annotations" data/train exp/aam
fi

if [ "$stage" -le 3 ] && [ "$stop_stage" -ge 3 ]; then
  log "Stage 3: AAM tracking at 100 fps: data/{train,dev,test}/video.scp -> data/*/feats.scp, exp/aam/track/*"
  for x in $sets; do
    steps/aam_track.sh --nj "$nj" --cmd "$train_cmd" --aam-config "$aam_conf" "data/$x" exp/aam/model "exp/aam/track/$x"
  done
  steps/aam_report.sh data/test exp/aam/model exp/aam/track/test exp/aam/report/test
fi

if [ "$stop_stage" -gt "$last_implemented_stage" ]; then
  log "stages after $last_implemented_stage are not implemented yet; stopped after stage $last_implemented_stage"
fi
log "Successfully finished. [elapsed=${SECONDS}s]"
