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
corpus=auto          # grid | synthetic | auto (GRID where it can be found, else the synthetic corpus)
speaker=s1           # GRID speaker
synthetic_num_utts=  # size of the synthetic corpus (default: conf/synthetic.yaml's)
synthetic_seed=      # seed of the synthetic corpus (default: conf/synthetic.yaml's)
synthetic_conf=conf/synthetic.yaml  # generator settings of the synthetic corpus
aam_conf=conf/aam.yaml      # AAM settings (stages 2-3)
dv_conf=conf/dv.yaml        # dynamic viseme settings (stage 4)
dnn_conf=conf/dnn/default.yaml   # the network and its training (stage 7)
dnn_systems="A B C D E DV PHDV"  # feature systems (conf/features/<system>.yaml) of stages 7-11 (PH is D)

help_message=$(cat <<EOM
Usage: $0 [options]
Options (defaults as set now):
  --stage <n>           first stage to run ($stage)
  --stop-stage <n>      last stage to run ($stop_stage)
  --nj <n>              parallel jobs ($nj)
  --corpus <name>       grid | synthetic | auto ($corpus); auto uses GRID (\$GRID, db.sh) and falls
                        back to the embedded synthetic corpus when GRID can neither be found nor
                        downloaded ("synth", the old name of "synthetic", is still accepted)
  --speaker <id>        GRID speaker ($speaker)
  --synthetic-num-utts <n>  utterances of the synthetic corpus (default: its config's)
  --synthetic-seed <n>      seed of the synthetic corpus (default: its config's)
  --synthetic-conf <file>   generator settings of the synthetic corpus ($synthetic_conf)
  --aam-conf <file>     AAM settings ($aam_conf)
  --dv-conf <file>      dynamic viseme settings ($dv_conf)
  --dnn-conf <file>     DNN network and training ($dnn_conf); another file trains into
                        exp/dnn_<system>_<its name>
  --dnn-systems <list>  feature systems of stages 7-11, conf/features/<system>.yaml ($dnn_systems)
Stages:
  0  data preparation        corpus root (db.sh)            -> data/{train,dev,test}/, data/corpus
  1  phone forced alignment  data/*/{wav.scp,text}          -> data/*/phones.ctm, exp/align/*/words.ctm
                             (skipped for corpora that ship phone timings)
  2  AAM landmarks + model   data/train/video.scp           -> exp/aam/{landmarks,model}
  3  AAM tracking, 100 fps   data/*/video.scp, exp/aam      -> data/*/feats.scp, exp/aam/track/*
  4  dynamic visemes         data/*/feats.scp, data/train/phones.ctm -> exp/dv, data/*/dv.ctm
  5  contextual labels       data/*/{text,phones.ctm,dv.ctm}, words.ctm
                                                            -> exp/labels/*/{labels,dv_labels}.scp
  6  feature dumping         exp/labels/* (inputs), data/*/feats.scp (outputs)
                                                            -> dump/*/{ids,numerics,outputs}.scp, dump/stats.npz
  7  DNN training            dump/                          -> exp/dnn_<system>/best.pt
  8  HSMM baseline           labels, AAM features           -> exp/hsmm             (not yet implemented)
  9  synthesis (fwd + MLPG)  exp/dnn_*, dump/test           -> exp/dnn_*/synth/test/feats.scp
  10 scoring and reports     exp/dnn_*/synth/test, data/test/feats.scp
                                                            -> exp/results/{RESULTS.md,*.json,figure1.png}, RESULTS.md
  11 rendering               the best system's synthesis, exp/aam/model, data/test/video.scp
                                                            -> exp/results/video/*.mp4, exp/results/contact_sheet.png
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

corpus=$(local/corpus.sh --speaker "$speaker" --stage "$stage" "$corpus" data)
log "corpus: $corpus"
sets="train dev test"
suffix=$(basename "$dnn_conf" .yaml)
[ "$suffix" = default ] && suffix= || suffix=_$suffix   # exp/dnn_<system><suffix>

if [ "$stage" -le 0 ] && [ "$stop_stage" -ge 0 ]; then
  log "Stage 0: data preparation: $corpus -> data/{train,dev,test}"
  local/data_prep.sh --nj "$nj" --cmd "$train_cmd" --speaker "$speaker" --synthetic-num-utts "$synthetic_num_utts" \
    --synthetic-seed "$synthetic_seed" --synthetic-conf "$synthetic_conf" "$corpus" data
fi

if [ "$stage" -le 1 ] && [ "$stop_stage" -ge 1 ]; then
  log "Stage 1: phone forced alignment: data/{train,dev,test}/{wav.scp,text} -> data/*/phones.ctm"
  for x in $sets; do
    steps/align_phones.sh --nj "$nj" --cmd "$train_cmd" "data/$x" "exp/align/$x"
  done
fi

if [ "$stage" -le 2 ] && [ "$stop_stage" -ge 2 ]; then
  log "Stage 2: AAM landmark bootstrap and model: data/train/video.scp -> exp/aam/model"
  steps/aam_build.sh --aam-config "$aam_conf" --annotations "$(local/annotations.sh data)" data/train exp/aam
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
  log "Stage 5: contextual labels: data/*/{text,phones.ctm,dv.ctm}, words.ctm -> exp/labels/*"
  for x in $sets; do
    steps/make_labels.sh "data/$x" "exp/align/$x" "exp/labels/$x"
  done
fi

if [ "$stage" -le 6 ] && [ "$stop_stage" -ge 6 ]; then
  log "Stage 6: feature archives: exp/labels/*, data/*/feats.scp -> dump/{train,dev,test}, dump/stats.npz"
  for x in $sets; do
    steps/dump_features.sh "data/$x" "exp/labels/$x" exp/dv "dump/$x"
  done
  steps/feature_stats.sh dump/train exp/dv dump/stats.npz exp/features
fi

if [ "$stage" -le 7 ] && [ "$stop_stage" -ge 7 ]; then
  log "Stage 7: DNN training ($dnn_conf): dump/ -> exp/dnn_{$(echo "$dnn_systems" | tr ' ' ',')}$suffix"
  mkdir -p exp/log
  # shellcheck disable=SC2086 # one system per line
  printf '%s\n' $dnn_systems > exp/dnn_systems.list
  n=$(wc -l < exp/dnn_systems.list)
  # One job per system, --nj at a time; each job runs steps/train_dnn.sh on its line of the list.
  $train_cmd --max-jobs-run "$nj" JOB=1:"$n" "exp/log/train_dnn$suffix.JOB.log" \
    "s=\$(sed -n JOBp exp/dnn_systems.list); steps/train_dnn.sh \${s} $dnn_conf dump exp/dv exp/dnn_\${s}$suffix"
  for s in $dnn_systems; do grep -h "^dnn_train:" "exp/dnn_$s$suffix/log/train.log" | tail -n 1 | sed "s/^/$s: /"; done
fi

if [ "$stage" -le 8 ] && [ "$stop_stage" -ge 8 ]; then
  log "Stage 8: the HSMM baseline is not implemented yet (a later issue); skipped"
fi

if [ "$stage" -le 9 ] && [ "$stop_stage" -ge 9 ]; then
  log "Stage 9: synthesis of the test set (forward + MLPG): exp/dnn_*/best.pt -> exp/dnn_*/synth/test/feats.scp"
  for s in $dnn_systems; do
    steps/synth_dnn.sh "exp/dnn_$s$suffix" dump test exp/dv
  done
fi

if [ "$stage" -le 10 ] && [ "$stop_stage" -ge 10 ]; then
  log "Stage 10: scoring: exp/dnn_*/synth/test vs data/test/feats.scp -> exp/results/{RESULTS.md,*.json,figure1.png}"
  systems=()
  for s in $dnn_systems; do systems+=("$s=exp/dnn_$s$suffix/synth/test/feats.scp"); done
  steps/score.sh --figure-systems B,C,PHDV data/test exp/results "${systems[@]}"
  cp exp/results/RESULTS.md RESULTS.md
fi

if [ "$stage" -le 11 ] && [ "$stop_stage" -ge 11 ]; then
  log "Stage 11: rendering the test set of the best system side by side with the real video -> exp/results/video"
  # shellcheck disable=SC2086 # the systems are separate arguments
  steps/render_best.sh --nj "$nj" --suffix "$suffix" data/test exp/aam exp/results $dnn_systems
fi

log "Successfully finished. [elapsed=${SECONDS}s]"
