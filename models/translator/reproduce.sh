#!/usr/bin/env bash
# Retrain models/translator from its config.json and check the result against the committed model.
#
#   models/translator/reproduce.sh [WORK]        (or: make reproduce-translator)
#
# Run from the repository root after `make setup`. WORK (default $V2C_DATA/reproduce_translator)
# gets the logs, the three members, their ensemble and the scores. The chain, about 4.7 h on
# 2 CPU cores (the renders 2 x 70 min, the features about 1 h, the members about 1.5 h):
#   1 the default corpus, 5,400 clips (v2c-dataset generate --clips 5400 --seed 0)
#   2 it grown to 10,800 clips in a copy (its videos hard-linked; only the new clips rendered)
#   3 the grown corpus's features with the committed hand network (two processes, one shard each)
#   4 the committed config's three members (v2c-train --config ... --member K, one thread each)
#   5 their ensemble (v2c-ensemble)
#   6 the ensemble and the committed model scored on the default corpus's val and test splits,
#     the decoder's own spelling (--no-respell) and both with the committed spellings.json
# It is resumable: run the same command again after a stop (Ctrl-C, a restart) and it goes on
# where it stopped: a stage whose marker WORK/done.K exists is skipped, the renders skip the clips
# already rendered, the features the clips already cached, and a member resumes from its
# checkpoint.pt. It prints (and writes to WORK/summary.txt) both models' BLEU_4 and exact match on
# val and test. Exit status 0 when the ensemble's test BLEU_4 is within TOLERANCE (0.03) of the
# committed model's, in both spellings; 3 when it is not; 1 when a step failed (see its log).
# It logs each stage (and where to follow its progress) to WORK/reproduce.log and the terminal.
# Environment: V2C_DATA (corpora and feature caches), TOLERANCE, CLIPS (see below).
set -euo pipefail

V=.venv/bin
test -x $V/v2c-train || { echo "reproduce.sh: run 'make setup' in the repository root first" >&2; exit 1; }
DATA=${V2C_DATA:-$HOME/.cache/v2c}
W=${1:-$DATA/reproduce_translator}
M=models/translator
C=$M/config.json
D=$DATA/sim_v2c_standard_s0
X=$DATA/sim_v2c_standard_s0_x2
E=$($V/python -c "import json; print(json.load(open('$C'))['extractor'])")
TOLERANCE=${TOLERANCE:-0.03}
CLIPS=${CLIPS:-5400}  # the default corpus's clips; fewer (with another V2C_DATA) only to try the chain out
mkdir -p "$W"

log() { echo "$(date -u +%FT%TZ) $*" | tee -a "$W/reproduce.log"; }
stage() { test -e "$W/done.$1"; }
mark() { touch "$W/done.$1"; log "stage $1 done"; }
both() { # wait for the two background jobs $1 and $2; fail if either failed
  local ok=0
  wait "$1" || ok=1
  wait "$2" || ok=1
  return $ok
}
run() { # $1 log file, then the command; its output goes to the log, a failure names it
  local out=$1; shift
  "$@" > "$out" 2>&1 || { log "failed: $* (see $out)"; exit 1; }
}
features() { # $1 corpus, $2 log stem, then v2c-features options (run in the background: exits its subshell)
  run "$W/$2.log" $V/v2c-features "$1" --extractor "$E" --hand-net $M/hand_net.pt --threads 1 "${@:3}"
}
member() { # $1 member index; a finished member is kept, a started one resumes
  local out=$W/member$1 r=()
  test -s "$out/metrics.json" && return 0
  test -e "$out/checkpoint.pt" && r=(--resume)
  run "$out.log" $V/v2c-train --config $C --member "$1" --dataset "$X" --hand-net $M/hand_net.pt \
    --test-splits test --threads 1 --out "$out" "${r[@]}"
}
score() { # $1 file stem, $2 the folder in WORK, then v2c-eval options: the committed model and the ensemble side by side
  local stem=$1; shift
  run "$W/$stem.log" $V/v2c-eval translation --model $M --model "$W/$1" --dataset "$D" --split val --split test \
    --threads 2 --markdown "$W/$stem.md" --json "$W/$stem.json" "${@:2}"
}

stage 1 || { log "1/6 the default corpus: $D (progress: $W/generate_default.log)"
  run "$W/generate_default.log" $V/v2c-dataset generate --clips "$CLIPS" --seed 0 --preset standard --out "$D"; mark 1; }
stage 2 || { log "2/6 the corpus grown to $((2 * CLIPS)) clips: $X (progress: $W/generate_grown.log)"
  (cd "$D" && md5sum ./*.txt ./*.json) > "$W/default_index.md5"
  test -d "$X" || { mkdir -p "$X" && cp -al "$D/videos" "$D/meta" "$X/" && cp "$D"/*.txt "$D"/*.json "$X/"; }
  run "$W/generate_grown.log" $V/v2c-dataset generate --clips $((2 * CLIPS)) --seed 0 --preset standard --out "$X"
  (cd "$D" && md5sum -c --quiet "$W/default_index.md5") || { log "the default corpus's index files changed"; exit 1; }
  mark 2; }
stage 3 || { log "3/6 features ($E) of $X (progress: $W/features0.log, features1.log)"
  features "$X" features0 --shard 0/2 & p=$!
  features "$X" features1 --shard 1/2 & both $p $! || exit 1
  mark 3; }
stage 4 || { log "4/6 the three members (progress: $W/member0.log, member1.log, then member2.log)"
  member 0 & p=$!  # ~9 GB each: two at once fit in 24 GB
  member 1 & both $p $! || exit 1
  member 2 & p=$!  # beside it, the default corpus's val and test features that stage 6 scores
  features "$D" features_default --split val --split test & both $p $! || exit 1
  mark 4; }
stage 5 || { log "5/6 their ensemble"
  run "$W/ensemble.log" $V/v2c-ensemble "$W/member0" "$W/member1" "$W/member2" --out "$W/ensemble" \
    --test-splits test --quiet; mark 5; }
stage 6 || { log "6/6 scored beside the committed model on $D"
  rm -rf "$W/ensemble_committed_spellings" && cp -r "$W/ensemble" "$W/ensemble_committed_spellings"
  cp $M/spellings.json "$W/ensemble_committed_spellings/"
  score score_own_spelling ensemble --no-respell
  score score_committed_spellings ensemble_committed_spellings
  mark 6; }

$V/python - "$W" "$TOLERANCE" <<'EOF'
import json, sys
w, tol = sys.argv[1], float(sys.argv[2])
ok, lines = True, []
for stem, what in (("score_own_spelling", "the decoder's own spelling"),
                   ("score_committed_spellings", "respelt by the committed spellings.json")):
    r = json.load(open(f"{w}/{stem}.json"))["results"]
    for split in ("val", "test"):
        a, b = r[split].values()  # in --model order: the committed model, the retrained ensemble
        d = b["BLEU_4"] - a["BLEU_4"]
        lines.append(f"{split:4s} {what:40s} BLEU_4 committed {a['BLEU_4']:.4f} retrained {b['BLEU_4']:.4f}"
                     f" ({d:+.4f}); exact {a['exact_match']:.1%} / {b['exact_match']:.1%}")
        ok &= split != "test" or abs(d) <= tol
lines.append(f"test BLEU_4 within {tol} of the committed model's: {'yes' if ok else 'no'}")
print("\n".join(lines))
open(f"{w}/summary.txt", "w").write("\n".join(lines) + "\n")
sys.exit(0 if ok else 3)
EOF
