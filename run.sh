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
dv_conf=conf/dv.yaml        # dynamic viseme settings (stage 4)
dnn_conf_dir=conf/dnn       # DNN system configs (stage 7): <dir>/<system>.yaml
dnn_systems="A B C D E DV PHDV"  # systems trained, synthesised and scored (PH is D)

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
  --dv-conf <file>      dynamic viseme settings ($dv_conf)
  --dnn-conf-dir <dir>  DNN system configs ($dnn_conf_dir)
  --dnn-systems <list>  systems of stages 7-11 ($dnn_systems)
Stages:
  0  data preparation        corpus root (db.sh)            -> data/{train,dev,test}/
  1  phone forced alignment  data/*/{wav.scp,text}          -> data/*/phones.ctm, exp/align/*
                             (skipped for corpora that ship phone timings)
  2  AAM landmarks + model   data/train/video.scp           -> exp/aam/{landmarks,model}
  3  AAM tracking, 100 fps   data/*/video.scp, exp/aam      -> data/*/feats.scp, exp/aam/track/*
  4  dynamic visemes         data/*/feats.scp, phones.ctm   -> exp/dv, data/*/dv.ctm
  5  contextual labels       data/*/{text,phones.ctm,dv.ctm} -> exp/labels/*/labels.scp (HTS style)
  6  feature dumping         labels, DVs, data/*/feats.scp  -> dump/*/{ids,numerics,outputs}.scp, dump/stats.npz
  7  DNN training            dump/                          -> exp/dnn_<system>/best.pt
  8  HSMM baseline           labels, AAM features           -> exp/hsmm             (not yet implemented)
  9  synthesis (fwd + MLPG)  exp/dnn_*, dump/test           -> exp/dnn_*/synth/test/feats.scp
  10 scoring and reports     synth, data/test/feats.scp     -> exp/results/{RESULTS.md,figure1.png}, RESULTS.md
  11 rendering               best system's synth, AAM model -> exp/results/video/*.mp4, contact_sheet.png
EOM
)

log "$0 $*"
. utils/parse_options.sh
if [ $# -ne 0 ]; then
  printf '%s\n' "$help_message" >&2
  exit 1
fi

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

if [ "$stage" -le 4 ] && [ "$stop_stage" -ge 4 ]; then
  log "Stage 4: dynamic visemes: data/train/feats.scp -> exp/dv, data/{train,dev,test}/dv.ctm"
  steps/dv_train.sh --dv-config "$dv_conf" data/train exp/dv data/dev data/test
fi

if [ "$stage" -le 5 ] && [ "$stop_stage" -ge 5 ]; then
  log "Stage 5: contextual labels: data/*/{text,phones.ctm,dv.ctm} -> exp/labels/*/labels.scp"
  for x in $sets; do
    words=data/$x/words.ctm
    [ -f "exp/align/$x/words.ctm" ] && words=exp/align/$x/words.ctm  # the aligner's, consistent with its phones
    steps/make_labels.sh "data/$x" "$words" "exp/labels/$x"
  done
fi

if [ "$stage" -le 6 ] && [ "$stop_stage" -ge 6 ]; then
  log "Stage 6: feature archives: labels, DVs, data/*/feats.scp -> dump/{train,dev,test}, dump/stats.npz"
  for x in $sets; do
    words=data/$x/words.ctm
    [ -f "exp/align/$x/words.ctm" ] && words=exp/align/$x/words.ctm
    steps/dump_features.sh "data/$x" "$words" exp/dv "dump/$x"
  done
  python3 -m vsynth.bin.dump_features stats dump/train dump/stats.npz
  num_dvs=$(python3 -c "import sys, numpy as np; print(len(np.load(sys.argv[1])['centroids']))" exp/dv/dv_model.npz)
  mkdir -p exp/features
  python3 -m vsynth.bin.dump_features dims "$num_dvs" exp/features/dims.json conf/features/*.yaml \
    | tee exp/features/dims.log
fi

if [ "$stage" -le 7 ] && [ "$stop_stage" -ge 7 ]; then
  log "Stage 7: DNN training: dump/ -> exp/dnn_{$(echo "$dnn_systems" | tr ' ' ',')}"
  mkdir -p exp/log
  # shellcheck disable=SC2086 # one system per line
  printf '%s\n' $dnn_systems > exp/dnn_systems.list
  n=$(wc -l < exp/dnn_systems.list)
  # One job per system, --nj at a time; each job runs steps/train_dnn.sh on its line of the list.
  $train_cmd --max-jobs-run "$nj" JOB=1:"$n" exp/log/train_dnn.JOB.log \
    "s=\$(sed -n JOBp exp/dnn_systems.list); steps/train_dnn.sh $dnn_conf_dir/\$s.yaml dump exp/dv exp/dnn_\$s"
  for s in $dnn_systems; do grep -h "^dnn_train:" "exp/dnn_$s/log/train.log" | tail -n 1 | sed "s/^/$s: /"; done
fi

if [ "$stage" -le 8 ] && [ "$stop_stage" -ge 8 ]; then
  log "Stage 8: the HSMM baseline is not implemented yet (a later issue); skipped"
fi

if [ "$stage" -le 9 ] && [ "$stop_stage" -ge 9 ]; then
  log "Stage 9: synthesis of the test set (forward + MLPG): exp/dnn_*/best.pt -> exp/dnn_*/synth/test/feats.scp"
  for s in $dnn_systems; do
    steps/synth_dnn.sh "exp/dnn_$s" dump test exp/dv
  done
fi

if [ "$stage" -le 10 ] && [ "$stop_stage" -ge 10 ]; then
  log "Stage 10: scoring: exp/dnn_*/synth/test vs data/test/feats.scp -> exp/results/{RESULTS.md,*.json,figure1.png}"
  systems=()
  for s in $dnn_systems; do systems+=("$s=exp/dnn_$s/synth/test/feats.scp"); done
  # PH is system D (every PH feature of Table 1): it is scored under both names.
  [ -f exp/dnn_D/synth/test/feats.scp ] && systems+=("PH=exp/dnn_D/synth/test/feats.scp")
  scps=()
  for s in $dnn_systems; do scps+=("exp/dnn_$s/synth/test/feats.scp"); done
  if utils/up_to_date.sh exp/results/.done data/test/feats.scp "${scps[@]}"; then
    log "exp/results is up to date; nothing to do"
  else
    python3 -m vsynth.bin.dnn_score --phones-ctm data/test/phones.ctm --figure-systems B,C,PHDV \
      data/test/feats.scp exp/results "${systems[@]}"
    cp exp/results/RESULTS.md RESULTS.md
    touch exp/results/.done
  fi
fi

if [ "$stage" -le 11 ] && [ "$stop_stage" -ge 11 ]; then
  # shellcheck disable=SC2086 # the systems are separate arguments
  best=$(python3 -m vsynth.bin.best_system exp/results $dnn_systems)
  log "Stage 11: rendering the test set of the best system ($best) side by side with the real video -> exp/results/video"
  steps/render.sh --nj "$nj" --caption "DNN $best" --pose-scp exp/aam/track/test/pose.scp \
    data/test "exp/dnn_$best/synth/test/feats.scp" exp/aam/model exp/results/video
  [ exp/results/contact_sheet.png -nt exp/results/video/.done ] \
    || python3 -m vsynth.bin.contact_sheet exp/results/video exp/results/contact_sheet.png
fi

log "Successfully finished. [elapsed=${SECONDS}s]"
